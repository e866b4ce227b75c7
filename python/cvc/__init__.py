"""cvc from Python: photonic (continuous-variable) circuits as fast differentiable functions.

A ``.cv`` file (or Strawberry Fields ``.xbb``) compiles to a :class:`Circuit`, whose ``run``,
``grad``, ``vjp`` and ``state`` take numpy arrays (a leading batch axis included) and call the
Rust executor without the GIL. :func:`train` runs the same PPO trainer as ``cvc train``;
:func:`load_run` reads a run directory back; :class:`Policy` replays a checkpoint.
``cvc.jax.function`` makes a circuit a JAX layer.
"""

from __future__ import annotations

import csv
import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _cvc
from ._cvc import CircuitError, TrainError

__all__ = [
    "Circuit",
    "CheckError",
    "CircuitError",
    "TrainError",
    "Diagnostic",
    "Param",
    "Tensor",
    "ProgressEvent",
    "ProgressBars",
    "Run",
    "Policy",
    "train",
    "load_run",
    "default_config",
]

__version__: str = _cvc.__version__

PathLike = Union[str, "os.PathLike[str]"]
ArrayLike = Any
"""Anything ``numpy.asarray`` takes: a number, a list, a numpy or JAX array."""


@dataclass(frozen=True)
class Diagnostic:
    """One error or warning about a circuit file (the fields of ``cvc check --format json``).

    Lines and columns are 1-based (columns count characters); they are ``None`` for a
    diagnostic without a location (an unreadable file).
    """

    code: str
    severity: str
    message: str
    file: Optional[str]
    line: Optional[int]
    column: Optional[int]
    end_line: Optional[int]
    end_column: Optional[int]
    help: Optional[str]
    notes: Tuple[str, ...]
    rendered: str
    """The report as ``cvc check`` prints it (without colour)."""

    @property
    def is_error(self) -> bool:
        return self.severity == "error"

    @staticmethod
    def _from_json(text: str, rendered: str) -> "Diagnostic":
        d = json.loads(text)
        end = d.get("end") or {}
        return Diagnostic(
            code=d["code"],
            severity=d["severity"],
            message=d["message"],
            file=d.get("file"),
            line=d.get("line"),
            column=d.get("column"),
            end_line=end.get("line"),
            end_column=end.get("column"),
            help=d.get("help"),
            notes=tuple(d.get("notes", ())),
            rendered=rendered,
        )


class CheckError(ValueError):
    """A circuit file with errors. ``report`` is the rendered text ``cvc check`` prints;
    ``diagnostics`` every error and warning as :class:`Diagnostic` data."""

    def __init__(self, report: str, diagnostics: Sequence[Diagnostic]):
        super().__init__(report)
        self.report: str = report
        self.diagnostics: List[Diagnostic] = list(diagnostics)

    @property
    def errors(self) -> List[Diagnostic]:
        return [d for d in self.diagnostics if d.is_error]


@dataclass(frozen=True)
class Tensor:
    """A declared input or output: its name, shape (``()`` for a scalar) and its slice
    ``[offset, offset + size)`` of the flat vector."""

    name: str
    shape: Tuple[int, ...]
    offset: int
    size: int


@dataclass(frozen=True)
class Param(Tensor):
    """A trainable param: as :class:`Tensor`, plus its initialiser (``"zeros"``, ``"const"``,
    ``"normal"``, ``"uniform"``) and the initialiser's arguments (value; mean, std; low, high)."""

    init: str = "zeros"
    init_args: Tuple[float, ...] = ()


Values = Union[ArrayLike, Mapping[str, ArrayLike], None]


class Circuit:
    """A compiled, differentiable circuit. Build it with :meth:`load` or :meth:`from_source`.

    Every evaluation takes ``inputs`` (a flat array ``(..., I)`` or a dict by input name of
    arrays ``(..., *shape)``; leading axes are a batch) and ``params`` (a flat array ``(P,)``,
    a dict by param name, or ``None`` for :meth:`init_params` ``(0)``, the values ``cvc run``
    uses without ``--params``). Results keep the batch axes.
    """

    def __init__(
        self,
        native: "_cvc.Compiled",
        warnings: Sequence[Diagnostic],
        path: Optional[Path],
        source: Optional[str],
        noise: Optional[Mapping[str, Any]] = None,
    ):
        self._c = native
        self.noise: Dict[str, Any] = dict(noise or {})
        """The noise settings it was compiled with (``loss``, ``loss_per``,
        ``detector_efficiency``, ``thermal_n``; only those given, ``{}`` for none)."""
        self.operators: str = "sf"
        """The operators it was compiled with: ``"sf"`` or ``"exact"``."""
        self.warnings: List[Diagnostic] = list(warnings)
        """The file's warnings (lints), as :class:`Diagnostic` data."""
        self.path: Optional[Path] = path
        """The file it was loaded from (``None`` for :meth:`from_source`)."""
        self.source: Optional[str] = source
        """The source text (for :meth:`from_source`)."""
        off = 0
        ins = []
        for name, shape in native.inputs:
            n = math.prod(shape)
            ins.append(Tensor(name, tuple(shape), off, n))
            off += n
        self._inputs = tuple(ins)
        off = 0
        ps = []
        for name, shape, init, args in native.params:
            n = math.prod(shape)
            ps.append(Param(name, tuple(shape), off, n, init, tuple(args)))
            off += n
        self._params = tuple(ps)
        self._outputs = tuple(Tensor(n, tuple(s), o, ln) for n, s, o, ln in native.outputs)

    # -- construction ---------------------------------------------------------------------

    @classmethod
    def load(
        cls,
        path: PathLike,
        *,
        dialect: Optional[str] = None,
        cutoff: Optional[int] = None,
        bind: Optional[Mapping[str, float]] = None,
        mixed: bool = False,
        max_bytes: int = 1 << 30,
        loss: Optional[float] = None,
        loss_per: Optional[str] = None,
        detector_efficiency: Optional[float] = None,
        thermal_n: Optional[float] = None,
        operators: Optional[str] = None,
    ) -> "Circuit":
        """Checks and compiles the file at ``path`` (and its includes).

        ``dialect``: ``"cv"`` or ``"xbb"`` (default: from the extension). ``cutoff``: overrides
        the file's ``cutoff_dim`` (``cvc run --cutoff``). ``bind``: values of free
        ``{parameters}`` (``--bind``). ``mixed``: simulate a density matrix even without loss
        channels. ``max_bytes``: refuse circuits whose buffers exceed it (``--max-bytes``).
        ``operators``: ``"sf"`` (the default: Strawberry Fields' decompositions of CXgate,
        CZgate, Pgate, Vgate and interferometers) or ``"exact"`` (their exact operators;
        ``--operators``, docs/language.md).

        The noise model (docs/noise.md; ``cvc run --loss --loss-per --detector-efficiency
        --thermal-n``): ``loss``, the fraction of a mode's energy lost per application
        (``LossChannel(1 - loss)``); ``loss_per``, ``"layer"`` (the default) or ``"gate"``;
        ``detector_efficiency``, ``LossChannel(eta)`` on every observed mode at the end;
        ``thermal_n``, the loss bath's mean photon number (``ThermalLossChannel``). The channels
        are inserted before compiling, so every ``run``, ``grad``, ``vjp`` and ``state`` sees
        them. Raises :class:`CheckError` when the file has errors, :class:`CircuitError` when
        it cannot be compiled as asked (a noise setting out of range included).
        """
        p = Path(path)
        noise = _noise_settings(loss, loss_per, detector_efficiency, thermal_n)
        native, js, rendered = _cvc.check(
            path=p,
            dialect=dialect,
            cutoff=cutoff,
            max_bytes=max_bytes,
            mixed=mixed,
            operators=operators,
            **noise,
        )
        return cls._finish(native, js, rendered, bind, p, None, noise, operators)

    @classmethod
    def from_source(
        cls,
        text: str,
        *,
        name: str = "<source>",
        dialect: str = "cv",
        cutoff: Optional[int] = None,
        bind: Optional[Mapping[str, float]] = None,
        mixed: bool = False,
        max_bytes: int = 1 << 30,
        loss: Optional[float] = None,
        loss_per: Optional[str] = None,
        detector_efficiency: Optional[float] = None,
        thermal_n: Optional[float] = None,
        operators: Optional[str] = None,
    ) -> "Circuit":
        """As :meth:`load`, for source text; ``name`` names it in diagnostics (includes
        resolve relative to its directory)."""
        noise = _noise_settings(loss, loss_per, detector_efficiency, thermal_n)
        native, js, rendered = _cvc.check(
            source=text,
            name=name,
            dialect=dialect,
            cutoff=cutoff,
            max_bytes=max_bytes,
            mixed=mixed,
            operators=operators,
            **noise,
        )
        return cls._finish(native, js, rendered, bind, None, text, noise, operators)

    @classmethod
    def _finish(cls, native, js, rendered, bind, path, source, noise, operators) -> "Circuit":
        diags = [Diagnostic._from_json(j, r) for j, r in zip(js, rendered)]
        if native is None:
            report = "".join(d.rendered for d in diags if d.is_error)
            raise CheckError(report, diags)
        c = cls(native, diags, path, source, noise)
        c.operators = operators or "sf"
        if bind:
            c.bind(**bind)
        return c

    def bind(self, **values: float) -> None:
        """Sets free ``{parameters}`` of an ``.xbb`` program by name (``cvc run --bind``)."""
        self._c.bind_free([(k, float(v)) for k, v in values.items()])

    # -- what it declares -----------------------------------------------------------------

    @property
    def name(self) -> str:
        """The program's ``name`` line."""
        return self._c.name

    @property
    def inputs(self) -> Tuple[Tensor, ...]:
        """Declared inputs, in the flat input order."""
        return self._inputs

    @property
    def params(self) -> Tuple[Param, ...]:
        """Declared params with their initialisers, in the flat parameter order."""
        return self._params

    @property
    def outputs(self) -> Tuple[Tensor, ...]:
        """Declared outputs, in the flat output order."""
        return self._outputs

    @property
    def param_names(self) -> List[str]:
        """Flat parameter names (``th[3]`` for element 3 of ``th``)."""
        return self._c.param_names

    @property
    def free_names(self) -> List[str]:
        """Names of the free ``{parameters}`` (see :meth:`bind`)."""
        return self._c.free_names

    @property
    def modes(self) -> int:
        return self._c.modes

    @property
    def cutoff(self) -> int:
        """The Fock cutoff the circuit was compiled at."""
        return self._c.cutoff

    @property
    def mixed(self) -> bool:
        """True when the state is a density matrix."""
        return self._c.mixed

    @property
    def input_size(self) -> int:
        """``I``: the length of the flat input vector."""
        return self._c.input_count

    @property
    def param_size(self) -> int:
        """``P``: the length of the flat parameter vector."""
        return self._c.param_count

    @property
    def output_size(self) -> int:
        """``O``: the length of the flat output vector."""
        return self._c.output_len

    @property
    def active_mask(self) -> np.ndarray:
        """Per flat param: it feeds an active gate's magnitude (the trainer's L2 mask)."""
        return np.asarray(self._c.active_mask, dtype=bool)

    def __repr__(self) -> str:
        src = str(self.path) if self.path is not None else "<source>"
        return (
            f"<cvc.Circuit {self.name or src!r}: {self.modes} modes, cutoff {self.cutoff}, "
            f"inputs {self.input_size}, params {self.param_size}, outputs {self.output_size}>"
        )

    # -- values -------------------------------------------------------------------------

    def init_params(self, seed: int = 0) -> np.ndarray:
        """The flat params ``(P,)`` drawn from each ``~ init`` (the values of
        ``cvc run --init-seed SEED``)."""
        return self._c.init_params(int(seed))

    def params_from_json(self, path_or_text: Union[PathLike, str]) -> np.ndarray:
        """The flat params of a ``--params`` JSON file or text (``{"NAME": [...]}`` or a
        training checkpoint)."""
        s = str(path_or_text)
        text = s if s.lstrip().startswith("{") else Path(s).read_text()
        return self._c.params_from_json(text)

    def flat_inputs(self, inputs: Values) -> np.ndarray:
        """``inputs`` as a float64 array ``(..., I)`` (a dict is packed in declaration order;
        inputs missing from it are zero, as with ``cvc run``)."""
        return _pack(inputs, self._inputs, self.input_size, "inputs", zero_missing=True)

    def flat_params(self, params: Values) -> np.ndarray:
        """``params`` as a float64 array ``(P,)`` (``None``: :meth:`init_params` ``(0)``)."""
        if params is None:
            return self.init_params(0)
        p = _pack(params, self._params, self.param_size, "params", zero_missing=False)
        if p.ndim != 1:
            raise CircuitError(f"params: expected shape ({self.param_size},), got {p.shape}")
        return p

    def split_outputs(self, flat: np.ndarray) -> Dict[str, np.ndarray]:
        """A flat output array ``(..., O)`` as a dict by output name of ``(..., *shape)``."""
        lead = flat.shape[:-1]
        if len(self._outputs) == 1 and self._outputs[0].shape == (self.output_size,):
            return {self._outputs[0].name: flat}
        return {
            o.name: flat[..., o.offset : o.offset + o.size].reshape(lead + o.shape)
            for o in self._outputs
        }

    def _rows(self, inputs: Values) -> Tuple[np.ndarray, Tuple[int, ...]]:
        x = self.flat_inputs(inputs)
        lead = x.shape[:-1]
        return x.reshape(math.prod(lead), self.input_size), lead

    def forward(self, inputs: ArrayLike, params: ArrayLike) -> np.ndarray:
        """Flat outputs ``(..., O)`` for flat inputs ``(..., I)`` and flat params ``(P,)``:
        the fastest call (no dicts), used by the JAX adapter."""
        x = _f64(inputs)
        p = _f64(params)
        if x.ndim <= 2:
            # one row or one batch axis: the native call takes and returns these shapes
            return self._c.forward(x, p)[0]
        lead = x.shape[:-1]
        out, _, _ = self._c.forward(x.reshape(math.prod(lead), self.input_size), p)
        return out.reshape(lead + (self.output_size,))

    def run(
        self,
        inputs: Values = None,
        params: Values = None,
        *,
        stats: bool = False,
        shots: Optional[int] = None,
        shot_seed: int = 0,
    ) -> Dict[str, np.ndarray]:
        """Outputs by name, each ``(..., *shape)`` (``cvc run``).

        ``stats=True`` adds, per mode, ``"mode.x"``, ``"mode.p"``, ``"mode.n"``,
        ``"mode.var_x"``, ``"mode.var_p"`` (each ``(..., modes)``, hbar = 2) and the squared norm
        ``"state.norm"`` ``(...)`` (unnormalised state, as ``cvc run`` reports them).
        ``shots=N`` replaces outputs and mode statistics by estimates from N outcomes each
        (``cvc run --shots N --shot-seed S``; batch row b draws from stream b of the seed, so
        row 0 is the command line's numbers); the norm stays exact.
        """
        if _plain(inputs, 2) and _plain(params, 1) and not stats:
            out = self._c.forward(inputs, params, False, shots, int(shot_seed))[0]
            return self.split_outputs(out)
        x, lead = self._rows(inputs)
        p = self.flat_params(params)
        out, st, norm = self._c.forward(x, p, stats, shots, int(shot_seed))
        res = self.split_outputs(out.reshape(lead + (self.output_size,)))
        if stats:
            st = st.reshape(lead + (self.modes, 5))
            for i, k in enumerate(("x", "p", "n", "var_x", "var_p")):
                res["mode." + k] = st[..., i]
            res["state.norm"] = norm.reshape(lead)
        return res

    def grad(
        self, inputs: Values = None, params: Values = None, *, wrt_inputs: bool = False
    ) -> Dict[str, Any]:
        """Outputs and Jacobians (``cvc grad``): ``{"outputs": {OUT: (..., *shape)},
        "jacobian": {OUT: {PARAM: (..., *out_shape, *param_shape)}}}``, and with
        ``wrt_inputs`` also ``"jacobian_inputs": {OUT: {INPUT: ...}}``; ``"flat"`` holds the
        flat ``(..., O, P)`` Jacobian (and ``"flat_inputs"`` ``(..., O, I)``)."""
        x, lead = self._rows(inputs)
        p = self.flat_params(params)
        out, jac, jin = self._c.jacobian(x, p, wrt_inputs)
        O, P, I = self.output_size, self.param_size, self.input_size
        jac = jac.reshape(lead + (O, P))
        res: Dict[str, Any] = {
            "outputs": self.split_outputs(out.reshape(lead + (O,))),
            "jacobian": _blocks(jac, self._outputs, self._params, lead),
            "flat": jac,
        }
        if wrt_inputs:
            jin = jin.reshape(lead + (O, I))
            res["jacobian_inputs"] = _blocks(jin, self._outputs, self._inputs, lead)
            res["flat_inputs"] = jin
        return res

    def vjp(
        self,
        inputs: Values,
        params: Values,
        cotangents: Union[ArrayLike, Mapping[str, ArrayLike]],
        *,
        wrt_inputs: bool = True,
    ) -> Dict[str, np.ndarray]:
        """One reverse pass per row: ``{"outputs": (..., O), "params": (P,), "inputs":
        (..., I)}`` where ``params`` is ``sum over rows of cot . d out / d params`` and
        ``inputs`` is each row's ``cot . d out / d inputs``. ``cotangents`` is flat
        ``(..., O)`` or a dict by output name (outputs missing from it get zero)."""
        if _plain(inputs, 2) and _plain(params, 1) and _plain(cotangents, 2):
            # flat float64 arrays, one row or one batch axis: straight to the native call
            out, gp, gi = self._c.vjp(inputs, params, cotangents, wrt_inputs)
            res = {"outputs": out, "params": gp}
            if wrt_inputs:
                res["inputs"] = gi
            return res
        x, lead = self._rows(inputs)
        p = self.flat_params(params)
        cot = _pack(cotangents, self._outputs, self.output_size, "cotangents", zero_missing=True)
        if cot.shape[:-1] != lead:
            cot = np.ascontiguousarray(np.broadcast_to(cot, lead + (self.output_size,)))
        if len(lead) <= 1:
            # one row or one batch axis: the native call takes and returns these shapes
            out, gp, gi = self._c.vjp(x.reshape(lead + (self.input_size,)), p, cot, wrt_inputs)
            res = {"outputs": out, "params": gp}
            if wrt_inputs:
                res["inputs"] = gi
            return res
        out, gp, gi = self._c.vjp(x, p, cot.reshape(x.shape[0], self.output_size), wrt_inputs)
        res = {"outputs": out.reshape(lead + (self.output_size,)), "params": gp}
        if wrt_inputs:
            res["inputs"] = gi.reshape(lead + (self.input_size,))
        return res

    def state(self, inputs: Values = None, params: Values = None) -> np.ndarray:
        """The final state (complex128): a ket ``(..., cutoff, ..., cutoff)`` with one axis per
        mode, or for a mixed circuit the density matrix ``(..., *ket_axes, *bra_axes)``. The
        state is unnormalised (the cutoff truncates it)."""
        x, lead = self._rows(inputs)
        p = self.flat_params(params)
        s = self._c.state(x, p)
        axes = (self.cutoff,) * (self.modes * (2 if self.mixed else 1))
        return s.reshape(lead + axes)


NOISE_KEYS = ("loss", "loss_per", "detector_efficiency", "thermal_n")
"""The noise model's channel settings (``[noise]`` in a config, ``--loss`` etc. on the
command line); ``shots`` is the model's fifth key, a per-call argument of :meth:`Circuit.run`."""


def _noise_settings(loss, loss_per, detector_efficiency, thermal_n) -> Dict[str, Any]:
    """The noise settings that were given (not ``None``), typed as the native call takes them."""
    given = dict(zip(NOISE_KEYS, (loss, loss_per, detector_efficiency, thermal_n)))
    out: Dict[str, Any] = {}
    for k, v in given.items():
        if v is not None:
            out[k] = str(v) if k == "loss_per" else float(v)
    return out


def _f64(a: ArrayLike) -> np.ndarray:
    """``a`` as a C-contiguous float64 array, the array itself when it already is one."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(a, dtype=np.float64)


def _plain(a: Any, max_ndim: int) -> bool:
    """``a`` is a C-contiguous float64 numpy array of 1 to ``max_ndim`` axes."""
    return (
        type(a) is np.ndarray
        and a.dtype == np.float64
        and 0 < a.ndim <= max_ndim
        and a.flags.c_contiguous
    )


def _vec(a: ArrayLike) -> np.ndarray:
    return _f64(a).reshape(-1)


def _pack(values: Any, decls: Sequence[Tensor], size: int, what: str, zero_missing: bool) -> np.ndarray:
    """A flat float64 array ``(..., size)`` from a flat array or a dict by declared name."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.flags.c_contiguous:
        # the common case first: no copy, no conversion
        if values.ndim and values.shape[-1] == size:
            return values
    if values is None:
        return np.zeros((size,), dtype=np.float64)
    if not isinstance(values, dict) and not isinstance(values, Mapping):
        a = _f64(values)
        if a.ndim == 0 or a.shape[-1] != size:
            if size == 1 and a.ndim == 0:
                return a.reshape(1)
            raise CircuitError(f"{what}: expected shape (..., {size}), got {a.shape}")
        return a
    known = {d.name for d in decls}
    unknown = [k for k in values if k not in known]
    if unknown:
        names = ", ".join(d.name for d in decls) or "none"
        raise CircuitError(f"{what}: no such name {', '.join(map(repr, unknown))} (declared: {names})")
    parts = {}
    lead: Tuple[int, ...] = ()
    for d in decls:
        if d.name not in values:
            if not zero_missing:
                raise CircuitError(f"{what}: no values for `{d.name}`")
            continue
        a = np.asarray(values[d.name], dtype=np.float64)
        n = len(d.shape)
        if a.shape[a.ndim - n :] != d.shape if n else False:
            raise CircuitError(f"{what}: `{d.name}` needs shape (..., {', '.join(map(str, d.shape))}), got {a.shape}")
        here = a.shape[: a.ndim - n]
        lead = np.broadcast_shapes(lead, here)
        parts[d.name] = a
    out = np.zeros(lead + (size,), dtype=np.float64)
    for d in decls:
        if d.name in parts:
            a = parts[d.name]
            out[..., d.offset : d.offset + d.size] = a.reshape(a.shape[: a.ndim - len(d.shape)] + (d.size,))
    return out


def _blocks(jac: np.ndarray, rows: Sequence[Tensor], cols: Sequence[Tensor], lead) -> Dict[str, Dict[str, np.ndarray]]:
    return {
        o.name: {
            c.name: jac[..., o.offset : o.offset + o.size, c.offset : c.offset + c.size].reshape(
                tuple(lead) + o.shape + c.shape
            )
            for c in cols
        }
        for o in rows
    }


# -- training ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ProgressEvent:
    """One progress report of :func:`train`: ``kind`` is ``"start"`` (``episode`` = episodes
    already done, on resume), ``"episode"`` (one finished; ``ma20`` is the mean return of the
    agent's last 20 episodes, ``eps_per_s`` its speed) or ``"finish"``."""

    kind: str
    agent: int
    episode: int
    episodes: int
    ma20: float
    eps_per_s: float


def default_config(path: Optional[PathLike] = None) -> Dict[str, Any]:
    """Every training setting with its default (or as the TOML file ``path`` resolves it):
    the keys :func:`train` takes."""
    return json.loads(_cvc.default_config(None if path is None else Path(path)))


def _fresh_run_dir(label: str) -> Path:
    base = Path("runs")
    i = 1
    while True:
        d = base / (label if i == 1 else f"{label}-{i}")
        if not (d / "config.toml").exists():
            return d
        i += 1


def train(
    circuit: Union[Circuit, PathLike, None] = None,
    *,
    env: Optional[str] = None,
    out: Optional[PathLike] = None,
    resume: Optional[PathLike] = None,
    config: Optional[PathLike] = None,
    jobs: int = 0,
    progress: Union[Callable[[ProgressEvent], Any], str, None] = None,
    **settings: Any,
) -> Dict[str, Any]:
    """Trains PPO agents exactly as ``cvc train`` does, returning ``summary.json`` as a dict.

    ``circuit``: a :class:`Circuit`, a ``.cv`` path, or ``None`` for the embedded
    re-uploading circuit (or with ``policy="mlp:8"``). ``env``: the environment name.
    ``settings``: any config key (``agents``, ``episodes``, ``seed``, ``actor_lr``, ...; see
    :func:`default_config`), applied over ``config`` (a TOML file) over the defaults, exactly
    as the command line's flags; unknown keys are refused. The noise model's settings may be
    given flat, as the command line's ``--loss``, ``--loss-per``, ``--detector-efficiency``
    and ``--thermal-n``: ``loss=0.05, loss_per="gate"`` sets ``noise.loss`` and
    ``noise.loss_per`` (a :class:`Circuit` loaded with noise settings brings its own, under
    those given here, and one loaded with ``operators="exact"`` trains with them). ``label``: the run's name; by default, as ``cvc train``, ``cartpole`` on
    CartPole and the environment id in lower case elsewhere (``pendulum-v1``), unless the
    ``config`` file names one. ``out``: the run directory (default ``runs/<label>``,
    ``runs/<label>-2``, ...). ``resume``: continue the run in that directory (only
    ``episodes`` and ``filter`` may change). ``jobs``: worker threads (results do not depend on
    it). ``progress``: called with a :class:`ProgressEvent` per agent per episode, on the
    calling thread; ``"tqdm"`` draws one tqdm bar per agent (:class:`ProgressBars`).

    The trainer runs without the GIL. Ctrl-C (KeyboardInterrupt), or an exception raised by
    ``progress``, makes every agent checkpoint at its current episode and stop; the exception
    then propagates and ``train(resume=run_dir)`` continues to exactly the results of an
    uninterrupted run.
    """
    interrupt_after = settings.pop("_interrupt_after", None)
    noise = {k: settings.pop(k) for k in NOISE_KEYS + ("shots",) if k in settings}
    if progress == "tqdm":
        progress = ProgressBars()
    elif isinstance(progress, str):
        raise ValueError(f'progress={progress!r}: expected a callable, "tqdm" or None')
    if resume is not None:
        if config is not None:
            raise TypeError("resume takes the run's own config.toml; drop config=")
        run = Path(resume)
        cfg = json.loads(_cvc.run_config(run))
    else:
        cfg = default_config(config)
    # As the command line: a label in the config file is kept, else the environment names it.
    label_given = "label" in settings or resume is not None or (
        cfg.get("label") != default_config(None).get("label")
    )
    cutoff_from_circuit = None
    if isinstance(circuit, Circuit):
        if circuit.path is None:
            # The trainer reads its circuit from a file: keep this one beside the run.
            tmp = Path(tempfile.mkdtemp(prefix="cvc-circuit-")) / "circuit.cv"
            tmp.write_text(circuit.source or "")
            cfg["circuit"] = str(tmp)
        else:
            cfg["circuit"] = str(circuit.path)
        cutoff_from_circuit = circuit.cutoff
        noise = {**circuit.noise, **noise}
        if circuit.operators != "sf" and "operators" not in settings and resume is None:
            cfg["operators"] = circuit.operators
    elif circuit is not None:
        cfg["circuit"] = os.fspath(circuit)
    if env is not None:
        cfg["env"] = env
    for k, v in settings.items():
        cfg[k] = v
    if noise:
        cfg["noise"] = {**cfg.get("noise", {}), **noise}
    if not label_given:
        cfg["label"] = _cvc.default_label(cfg["env"])
    if cutoff_from_circuit is not None and "cutoff" not in settings and resume is None:
        cfg["cutoff"] = cutoff_from_circuit
    run = Path(resume) if resume is not None else Path(out) if out is not None else _fresh_run_dir(cfg.get("label", "cartpole"))

    def relay(kind, agent, episode, total, ma20, rate):
        if progress is not None:
            progress(ProgressEvent(kind, agent, episode, total, ma20, rate))

    text = _cvc.train(
        json.dumps(cfg),
        run,
        resume=resume is not None,
        jobs=int(jobs),
        progress=relay if progress is not None else None,
        interrupt_after=interrupt_after,
    )
    return json.loads(text)


class ProgressBars:
    """A :func:`train` progress callback drawing one bar per agent with tqdm, or with any
    class taking tqdm's arguments (``total``, ``initial``, ``desc``, ``position``, ``leave``)
    and offering its ``update(n)``, ``set_postfix_str(s, refresh=...)`` and ``close()``.

    ``train(..., progress=cvc.ProgressBars())`` (or ``progress="tqdm"``) shows, per agent, the
    episodes done out of the run's, the speed, and the moving average of the last 20 returns
    as ``MA20``, like ``cvc train``'s bars. ``bar``: the bar class (default ``tqdm.auto.tqdm``,
    which draws in a terminal and as a widget in a notebook); ``kwargs`` go to every bar.
    """

    def __init__(self, bar: Optional[Callable[..., Any]] = None, **kwargs: Any):
        if bar is None:
            try:
                from tqdm.auto import tqdm as bar
            except ImportError as e:
                raise ImportError(
                    "cvc.ProgressBars draws with tqdm: pip install tqdm (or pass bar=...)"
                ) from e
        self._bar = bar
        self._kwargs = kwargs
        self.bars: Dict[int, Any] = {}
        """The bar of each agent that has started, by agent index."""
        self._done: Dict[int, int] = {}

    def __call__(self, e: ProgressEvent) -> None:
        if e.kind == "start":
            self.bars[e.agent] = self._bar(
                total=e.episodes,
                initial=e.episode,
                desc=f"agent {e.agent}",
                position=e.agent,
                leave=True,
                **self._kwargs,
            )
            self._done[e.agent] = e.episode
            return
        b = self.bars.get(e.agent)
        if b is None:
            return
        if e.kind == "episode":
            b.update(e.episode - self._done[e.agent])
            self._done[e.agent] = e.episode
            b.set_postfix_str(f"MA20 {e.ma20:.1f}", refresh=False)
        elif e.kind == "finish":
            b.close()


@dataclass
class Run:
    """A training run read back by :func:`load_run`.

    ``episodes[i]`` holds agent i's ``episodes.csv`` as a dict by column (``episode``,
    ``return``, ``length``, ``policy_loss``, ..., ``wall_s``, ``cpu_s``) of numpy arrays
    (NaN where an episode had no update); ``returns`` stacks the returns ``(agents, n)`` when
    every agent has ``n`` episodes.
    """

    path: Path
    config: Dict[str, Any]
    summary: Optional[Dict[str, Any]]
    """``summary.json`` (``None`` for a run that has not finished)."""
    episodes: List[Dict[str, np.ndarray]] = field(default_factory=list)

    @property
    def returns(self) -> np.ndarray:
        rs = [e["return"] for e in self.episodes]
        if rs and all(len(r) == len(rs[0]) for r in rs):
            return np.stack(rs)
        raise ValueError("agents have different episode counts; use run.episodes[i]['return']")

    def checkpoint(self, agent: int = 0) -> Path:
        """Path of agent ``agent``'s checkpoint (for :class:`Policy`)."""
        return self.path / f"agent_{agent:03d}" / "checkpoint.json"


def _read_csv(path: Path) -> Dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    cols: Dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        vals = [float(r[j]) if r[j] != "" else np.nan for r in body]
        dtype = np.int64 if name in ("episode", "length", "skipped_updates") else np.float64
        cols[name] = np.asarray(vals, dtype=np.float64).astype(dtype)
    return cols


def load_run(run: PathLike) -> Run:
    """Reads a run directory: its config, ``summary.json`` and every agent's episodes."""
    p = Path(run)
    cfg = json.loads(_cvc.run_config(p))
    sp = p / "summary.json"
    summary = json.loads(sp.read_text()) if sp.exists() else None
    eps = []
    for i in range(int(cfg["agents"])):
        f = p / f"agent_{i:03d}" / "episodes.csv"
        if f.exists():
            eps.append(_read_csv(f))
    return Run(p, cfg, summary, eps)


class Policy:
    """The trained actor of a checkpoint (``agent_NNN/checkpoint.json``), rebuilt as
    ``cvc eval`` rebuilds it."""

    def __init__(self, native: "_cvc.NativePolicy"):
        self._p = native

    @classmethod
    def load(cls, checkpoint: PathLike, *, seed: int = 12345) -> "Policy":
        """Loads a checkpoint; ``seed`` seeds the action sampling as ``cvc eval --seed``."""
        return cls(_cvc.NativePolicy(Path(checkpoint), int(seed)))

    @property
    def config(self) -> Dict[str, Any]:
        """The run's configuration."""
        return json.loads(self._p.config)

    @property
    def episode(self) -> int:
        """Episodes completed when the checkpoint was written."""
        return self._p.episode

    @property
    def obs_dim(self) -> int:
        """Numbers per observation the policy reads."""
        return self._p.obs_dim

    @property
    def discrete(self) -> bool:
        """The action space is Discrete (actions are indices; :meth:`logits` are logits)."""
        return self._p.discrete

    @property
    def output_len(self) -> int:
        """Policy outputs per observation: the logits, or a Gaussian policy's means."""
        return self._p.output_len

    @property
    def action_len(self) -> int:
        """Numbers per action (1 for a discrete action)."""
        return self._p.action_len

    def _obs(self, obs: ArrayLike) -> Tuple[np.ndarray, Tuple[int, ...]]:
        o = _f64(obs)
        lead = o.shape[:-1]
        return o.reshape(math.prod(lead), self.obs_dim), lead

    def logits(self, obs: ArrayLike) -> np.ndarray:
        """Policy outputs ``(..., output_len)`` for observations ``(..., obs_dim)``."""
        o, lead = self._obs(obs)
        return self._p.logits(o).reshape(lead + (self.output_len,))

    def probs(self, obs: ArrayLike) -> np.ndarray:
        """Action probabilities ``softmax(logits)`` of a discrete policy."""
        if not self.discrete:
            raise ValueError("probs: the policy's actions are continuous")
        z = self.logits(obs)
        e = np.exp(z - z.max(axis=-1, keepdims=True))
        return e / e.sum(axis=-1, keepdims=True)

    def act(self, obs: ArrayLike, greedy: bool = False) -> Union[int, np.ndarray]:
        """The action for one observation, or actions for a batch ``(..., obs_dim)``: the
        distribution's mode with ``greedy`` (the most probable action, a Gaussian's mean),
        else a sample drawn with the policy's seeded generator, one row after another.
        Discrete actions are ints (``(...)`` int64 for a batch); continuous ones float arrays
        ``(..., action_len)``."""
        o, lead = self._obs(obs)
        a = self._p.act(o, bool(greedy))
        if self.discrete:
            a = a[:, 0].astype(np.int64)
            return int(a[0]) if lead == () else a.reshape(lead)
        return a.reshape(lead + (self.action_len,))

    def evaluate(self, episodes: int = 10, *, greedy: bool = False, seed: int = 12345) -> np.ndarray:
        """``cvc eval``: the returns of ``episodes`` episodes on fresh resets seeded by ``seed``."""
        return _cvc.evaluate(self._p.path, int(episodes), bool(greedy), int(seed))
