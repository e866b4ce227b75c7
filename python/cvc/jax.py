"""A circuit as a JAX function: ``f = cvc.jax.function(circuit)``, then ``f(inputs, params)``
is usable under ``jax.jit``, ``jax.grad``, ``jax.vjp`` and ``jax.vmap``.

The forward and reverse passes run in the Rust executor through ``jax.pure_callback``; the
gradient is a ``jax.custom_vjp`` whose backward pass is :meth:`cvc.Circuit.vjp` (one reverse
pass per row, parameter gradients summed over the rows), so it equals ``Circuit.grad``'s
Jacobian contracted with the cotangent. Values are computed in float64; enable
``jax.config.update("jax_enable_x64", True)`` to receive them without rounding to float32.

Pass a batch as a leading axis of ``inputs`` (``(B, I)`` with shared ``params``): it is one
callback on the batch kernel. ``jax.vmap`` also works, one callback per element.
"""

from __future__ import annotations

from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np

from . import Circuit

__all__ = ["function"]


def function(circuit: Circuit, *, output: Optional[str] = None) -> Callable[[Any, Any], Any]:
    """Wraps ``circuit`` as ``f(inputs, params) -> outputs``.

    ``inputs``: ``(..., I)`` flat inputs (``I = circuit.input_size``; ``(..., 0)`` for a circuit
    without inputs); ``params``: ``(P,)`` flat params. Returns the flat outputs ``(..., O)``, or
    with ``output="NAME"`` that output alone, ``(..., *shape)``. Differentiable in both
    arguments.
    """
    I, P, O = circuit.input_size, circuit.param_size, circuit.output_size
    sel = None
    if output is not None:
        matches = [o for o in circuit.outputs if o.name == output]
        if not matches:
            names = ", ".join(o.name for o in circuit.outputs) or "none"
            raise ValueError(f"the circuit has no output `{output}` (outputs: {names})")
        sel = matches[0]

    def _forward_np(x, p):
        x = np.asarray(x, dtype=np.float64)
        p = np.asarray(p, dtype=np.float64)
        return circuit.forward(x, p)

    def _vjp_np(x, p, g):
        x = np.asarray(x, dtype=np.float64)
        p = np.asarray(p, dtype=np.float64)
        g = np.asarray(g, dtype=np.float64)
        r = circuit.vjp(x, p, g, wrt_inputs=True)
        return r["inputs"], r["params"]

    def _check(x, p):
        if x.shape[-1:] != (I,):
            raise ValueError(f"inputs: expected shape (..., {I}), got {x.shape}")
        if p.shape != (P,):
            raise ValueError(f"params: expected shape ({P},), got {p.shape}")

    @jax.custom_vjp
    def flat(inputs, params):
        x, p = jnp.asarray(inputs), jnp.asarray(params)
        _check(x, p)
        dt = jnp.result_type(x, p, jnp.float32)
        shape = jax.ShapeDtypeStruct(x.shape[:-1] + (O,), dt)
        return jax.pure_callback(
            lambda a, b: _forward_np(a, b).astype(dt), shape, x, p, vmap_method="sequential"
        )

    def flat_fwd(inputs, params):
        return flat(inputs, params), (jnp.asarray(inputs), jnp.asarray(params))

    def flat_bwd(res, g):
        x, p = res
        shapes = (jax.ShapeDtypeStruct(x.shape, x.dtype), jax.ShapeDtypeStruct(p.shape, p.dtype))

        def cb(a, b, c):
            gi, gp = _vjp_np(a, b, c)
            return gi.astype(x.dtype), gp.astype(p.dtype)

        return jax.pure_callback(cb, shapes, x, p, g, vmap_method="sequential")

    flat.defvjp(flat_fwd, flat_bwd)

    if sel is None:
        return flat

    def named(inputs, params):
        y = flat(inputs, params)
        return y[..., sel.offset : sel.offset + sel.size].reshape(y.shape[:-1] + sel.shape)

    return named
