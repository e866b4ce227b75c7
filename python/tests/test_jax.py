"""`cvc.jax.function`: values and gradients under `jax.grad`, `jax.jit`, `jax.vmap` equal the
circuit's own `grad` (Jacobian rows exactly), and a small hybrid model trains."""

import numpy as np
import pytest

import cvc

jax = pytest.importorskip("jax", reason="jax is not installed (pip install 'jax[cpu]')")
jnp = jax.numpy
jax.config.update("jax_enable_x64", True)
import cvc.jax as cjax  # noqa: E402


@pytest.fixture(scope="module")
def circ(circuits):
    return cvc.Circuit.load(circuits / "cartpole_single.cv")


def test_values_and_gradients_equal_grad(circ):
    f = cjax.function(circ)
    p = circ.init_params(4)
    x = np.array([0.2, -0.1])
    g = circ.grad(x, p, wrt_inputs=True)
    assert np.array_equal(np.asarray(f(x, p)), g["outputs"]["logits"])
    for i in range(2):
        gx, gp = jax.grad(lambda a, b: f(a, b)[i], argnums=(0, 1))(jnp.asarray(x), jnp.asarray(p))
        assert np.array_equal(np.asarray(gp), g["flat"][i])
        assert np.array_equal(np.asarray(gx), g["flat_inputs"][i])
    gp = jax.jit(jax.grad(lambda b: f(x, b)[1]))(p)
    assert np.array_equal(np.asarray(gp), g["flat"][1])


def test_batch_and_vmap(circ):
    f = cjax.function(circ, output="logits")
    p = circ.init_params(1)
    xs = np.random.default_rng(2).normal(size=(5, 2))
    w = np.arange(10.0).reshape(5, 2)

    def loss(b):
        return jnp.sum(w * f(xs, b))

    g = circ.grad(xs, p)["flat"]
    expect = np.einsum("bo,bop->p", w, g)
    np.testing.assert_allclose(np.asarray(jax.jit(jax.grad(loss))(p)), expect, rtol=1e-12, atol=1e-14)
    v = jax.vmap(f, in_axes=(0, None))(xs, p)
    assert np.array_equal(np.asarray(v), circ.run(xs, p)["logits"])
    gv = jax.grad(lambda b: jnp.sum(w * jax.vmap(f, in_axes=(0, None))(xs, b)))(p)
    np.testing.assert_allclose(np.asarray(gv), expect, rtol=1e-12, atol=1e-14)


def test_hybrid_model_learns(circ):
    """A linear layer feeding the circuit, trained by gradient descent on a tiny regression."""
    f = cjax.function(circ)
    rng = np.random.default_rng(0)
    xs = rng.normal(size=(8, 3))
    target = np.tanh(xs[:, :2]) * 0.3

    def loss(theta):
        w, p = theta
        return jnp.mean((f(jnp.tanh(xs @ w), p) - target) ** 2)

    theta = (jnp.asarray(rng.normal(size=(3, 2)) * 0.5), jnp.asarray(circ.init_params(0)))
    step = jax.jit(jax.value_and_grad(loss))
    first, _ = step(theta)
    for _ in range(15):
        val, g = step(theta)
        theta = jax.tree_util.tree_map(lambda a, b: a - 0.2 * b, theta, g)
    assert float(loss(theta)) < 0.8 * float(first)


def test_float32_inputs(circ):
    jax.config.update("jax_enable_x64", False)
    try:
        f = cjax.function(circ)
        y = f(jnp.zeros(2, dtype=jnp.float32), jnp.asarray(circ.init_params(0), dtype=jnp.float32))
        assert y.dtype == jnp.float32
        np.testing.assert_allclose(np.asarray(y), circ.run([0.0, 0.0], circ.init_params(0).astype(np.float32))["logits"], rtol=1e-6)
    finally:
        jax.config.update("jax_enable_x64", True)


def test_unknown_output(circ):
    with pytest.raises(ValueError, match="no output"):
        cjax.function(circ, output="nope")
