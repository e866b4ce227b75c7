"""Type stubs of the native module `cvc._cvc` (PyO3). Use the documented wrappers in `cvc`."""

from os import PathLike
from typing import Callable, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class CircuitError(ValueError):
    """A circuit that checked cleanly cannot be compiled or evaluated as asked."""

class TrainError(RuntimeError):
    """Training could not start or continue."""

F64 = npt.NDArray[np.float64]

class Compiled:
    """A program that checked cleanly, compiled for the executor."""

    @property
    def name(self) -> str: ...
    @property
    def modes(self) -> int: ...
    @property
    def cutoff(self) -> int: ...
    @property
    def mixed(self) -> bool: ...
    @property
    def input_count(self) -> int: ...
    @property
    def param_count(self) -> int: ...
    @property
    def output_len(self) -> int: ...
    @property
    def inputs(self) -> List[Tuple[str, List[int]]]: ...
    @property
    def params(self) -> List[Tuple[str, List[int], str, List[float]]]: ...
    @property
    def outputs(self) -> List[Tuple[str, List[int], int, int]]: ...
    @property
    def param_names(self) -> List[str]: ...
    @property
    def free_names(self) -> List[str]: ...
    @property
    def active_mask(self) -> List[bool]: ...
    def bind_free(self, values: List[Tuple[str, float]]) -> None: ...
    def init_params(self, seed: int) -> F64:
        """Flat params `(P,)` drawn from each `~ init` (as `cvc run --init-seed`)."""
    def params_from_json(self, text: str) -> F64: ...
    def forward(
        self, inputs: F64, params: F64, stats: bool = False, shots: Optional[int] = None, shot_seed: int = 0
    ) -> Tuple[F64, Optional[F64], Optional[F64]]:
        """Outputs `(B, O)` (or `(O,)` for one row `(I,)`); with `stats` per-mode
        `(B, M, 5)` and norms `(B,)`."""
    def jacobian(self, inputs: F64, params: F64, wrt_inputs: bool = False) -> Tuple[F64, F64, Optional[F64]]:
        """Outputs `(B, O)`, `d out/d params` `(B, O, P)`, `d out/d inputs` `(B, O, I)`."""
    def vjp(
        self, inputs: F64, params: F64, cotangents: F64, wrt_inputs: bool = True
    ) -> Tuple[F64, F64, Optional[F64]]:
        """Outputs `(B, O)`, summed parameter gradient `(P,)`, input gradients `(B, I)`."""
    def state(self, inputs: F64, params: F64) -> npt.NDArray[np.complex128]:
        """Final states `(B, D)`."""
    def bench_native(self, kind: str, inputs: F64, params: F64, reps: int) -> float:
        """Seconds per call of the Rust work of `forward` (`"forward"`) or `vjp` (`"vjp"`)."""

def check(
    *,
    path: Optional[PathLike[str]] = None,
    source: Optional[str] = None,
    name: Optional[str] = None,
    dialect: Optional[str] = None,
    cutoff: Optional[int] = None,
    max_bytes: int = ...,
    mixed: bool = False,
    max_state_bytes: int = ...,
    loss: Optional[float] = None,
    loss_per: Optional[str] = None,
    detector_efficiency: Optional[float] = None,
    thermal_n: Optional[float] = None,
    operators: Optional[str] = None,
) -> Tuple[Optional[Compiled], List[str], List[str]]:
    """The compiled circuit (None on errors), diagnostics as JSON lines, and rendered; the
    noise settings insert the noise model's channels before compiling."""

class NativePolicy:
    def __init__(self, checkpoint: PathLike[str], seed: int = 12345) -> None: ...
    @property
    def config(self) -> str: ...
    @property
    def episode(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def output_len(self) -> int: ...
    @property
    def action_len(self) -> int: ...
    @property
    def discrete(self) -> bool: ...
    @property
    def path(self) -> PathLike[str]: ...
    def logits(self, obs: F64) -> F64: ...
    def act(self, obs: F64, greedy: bool) -> F64: ...

def train(
    config: str,
    run: PathLike[str],
    resume: bool = False,
    jobs: int = 0,
    progress: Optional[Callable[[str, int, int, int, float, float], object]] = None,
    interrupt_after: Optional[int] = None,
) -> str:
    """Runs the trainer on a JSON config; returns summary.json."""

def default_config(path: Optional[PathLike[str]] = None) -> str: ...
def run_config(run: PathLike[str]) -> str: ...
def default_label(env: str) -> str:
    """The label `cvc train` gives a run on `env` when nothing names one."""
def evaluate(checkpoint: PathLike[str], episodes: int = 10, greedy: bool = False, seed: int = 12345) -> F64: ...
