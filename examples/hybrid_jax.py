"""A hybrid model: a classical linear layer feeding a photonic circuit, trained with JAX.

The circuit (circuits/cartpole_single.cv: two modes, 42 params) maps a 2-vector to two
expectation values; a 4 -> 2 tanh layer in front of it learns, with the circuit's params,
to reproduce a target function of 4 features. Gradients of the circuit come from cvc's
adjoint reverse pass through `cvc.jax.function`.

    python examples/hybrid_jax.py        (after `pip install .` and `pip install jax`)
"""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import cvc
import cvc.jax

jax.config.update("jax_enable_x64", True)

circuit = cvc.Circuit.load(Path(__file__).resolve().parents[1] / "circuits" / "cartpole_single.cv")
layer = cvc.jax.function(circuit, output="logits")

rng = np.random.default_rng(0)
features = rng.normal(size=(32, 4))
targets = 0.3 * np.stack([np.tanh(features[:, 0] - features[:, 1]), np.sin(features[:, 2])], axis=1)


def loss(model):
    w, b, theta = model
    hidden = jnp.tanh(features @ w + b)  # (32, 2): the circuit's input s
    return jnp.mean((layer(hidden, theta) - targets) ** 2)


model = (jnp.asarray(rng.normal(size=(4, 2)) * 0.5), jnp.zeros(2), jnp.asarray(circuit.init_params(0)))
step = jax.jit(jax.value_and_grad(loss))
lr = 0.1
for i in range(30):
    value, grads = step(model)
    model = jax.tree_util.tree_map(lambda p, g: p - lr * g, model, grads)
    if i % 5 == 0:
        print(f"step {i:2d}  loss {float(value):.5f}")
print(f"final    loss {float(loss(model)):.5f}")
