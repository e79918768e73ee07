"""Gradients of whole runs in float64: each Params leaf against central
differences on a fluid run, the cantilever (static and dynamic) and a coupled plate, each
also forward mode (jvp) against reverse mode (vjp); the finite-difference error against
its step; one compiled step per scene structure.

The steps of the central differences are chosen per leaf from the error-against-step
sweep (``test_central_difference_error_against_its_step``): truncation falls as eps^2
and round-off (and the CG tolerance, 1e-10) grows as 1/eps. The runs use Wendland C2:
the paper's modified Gaussian has a force jump at its cut-off (its slope there is
exp(-9) of its peak's), which a time-stepped run turns into jumps of the result when a
pair crosses the cut-off one step earlier or later (measured on the hydrostatic plate:
0.4 % off in the rho0 derivative at every step from 1e-3 to 1e-5; Wendland: 2e-7). The
fluid column keeps Wendland at h = 1.3 dx with virtual walls, where its steps were swept.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, small_tank

import jaxfsi
from jaxfsi import params as P


def _at(params, name, index, value):
    leaf = P.get(params, name)
    return P.replace(params, name, leaf.reshape(-1).at[index].set(value).reshape(leaf.shape))


class Compiled:
    """A scalar loss of a run, compiled once: value, reverse-mode gradient, forward-mode
    directional derivative."""

    def __init__(self, loss):
        self.value = jax.jit(loss)
        self.grad = jax.jit(jax.grad(loss))
        self.jvp = jax.jit(lambda p, t: jax.jvp(loss, (p,), (t,))[1])


def _checked_gradient(f: Compiled, params, steps, rel=1e-4):
    """The reverse-mode gradient of ``f`` against central differences for each ``(name,
    index) -> relative step``, and forward against reverse mode for a random tangent v
    (jvp . v = grad . v, the dot-product test). Returns the gradient."""
    grad = f.grad(params)
    for (name, index), step in steps.items():
        x0 = float(P.get(params, name).reshape(-1)[index])
        eps = step * abs(x0)
        fd = central_difference(lambda x, name=name, index=index: f.value(_at(params, name, index, x)), x0,
                                eps)
        ad = float(P.get(grad, name).reshape(-1)[index])
        assert abs(fd) > 0, f"the run does not depend on {name}"
        assert ad == pytest.approx(fd, rel=rel), name
    leaves = jax.tree.leaves(params)
    keys = jax.random.split(jax.random.key(0), len(leaves))
    tangent = jax.tree.unflatten(jax.tree.structure(params), [
        leaf * jax.random.normal(k, jnp.shape(leaf), leaf.dtype) for leaf, k in zip(leaves, keys)])
    forward_mode = float(f.jvp(params, tangent))
    reverse_mode = sum(float(jnp.sum(g * t)) for g, t in zip(jax.tree.leaves(grad), jax.tree.leaves(tangent)))
    assert forward_mode == pytest.approx(reverse_mode, rel=1e-9)
    return grad


def _column(**overrides):
    params = jaxfsi.Params(c0=15.0, alpha=0.05, nu=1e-5, gravity=(0.0, -9.81))
    tank = np.array([[0.0, 0.6], [0.0, 0.0], [0.5, 0.0], [0.5, 0.6]])
    kwargs = dict(dx=0.025, fluid=[jaxfsi.rectangle(0.0, 0.0, 0.2, 0.3)], walls=[tank],
                  lower=(-0.1, -0.1), upper=(0.6, 0.7), params=params, v_ref=2.0, t_end=0.1,
                  initial_pressure=lambda x: 0.0 * x[:, 0],
                  sph=jaxfsi.SPHOptions("wendland", h_factor=1.3, wall_model="virtual", shepard_every=10),
                  observers=[("p1", jaxfsi.PressureProbe(((0.0, 0.05),)))])
    kwargs.update(overrides)
    return jaxfsi.make_scene("column", **kwargs)


N_STEPS = 200
# relative central-difference steps, from the sweep below (fluid run, float64)
FLUID_STEPS = {("c0", 0): 1e-6, ("alpha", 0): 1e-4, ("rho0", 0): 1e-4, ("nu", 0): 1e-2,
               ("delta", 0): 1e-4, ("gravity", 1): 1e-5}


@pytest.fixture(scope="module")
def column():
    """The collapsing column and its P1 pressure integral over 200 steps [Pa s]."""
    scene = _column()

    def p1_integral(params):
        return jnp.sum(jaxfsi.rollout(scene, params, N_STEPS)[1].observers["p1"][:, 0]) * scene.dt

    return scene, Compiled(p1_integral)


def test_fluid_run_gradient_matches_central_differences(column):
    """200 steps of a collapsing column: d(P1 pressure integral)/d(each Params leaf)."""
    scene, f = column
    _checked_gradient(f, scene.params, FLUID_STEPS)


def test_central_difference_error_against_its_step(column):
    """The sweep that picks the steps: the central difference's error against the
    reverse-mode derivative falls as eps^2 (truncation) down to a floor and rises again
    as round-off / eps; the chosen step sits at the floor."""
    scene, f = column
    ad = float(f.grad(scene.params).c0)
    c0 = float(scene.params.c0)
    steps = [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]
    errors = []
    for step in steps:
        eps = step * c0
        fd = central_difference(lambda c: f.value(scene.params.replace(c0=c)), c0, eps)
        errors.append(abs(fd - ad) / abs(ad))
    print("\n".join(f"step {s:.0e}: relative error {e:.2e}" for s, e in zip(steps, errors)))
    chosen = errors[steps.index(FLUID_STEPS["c0", 0])]
    assert chosen < 1e-6
    assert 50 * errors[1] < errors[0]  # eps^2: a decade of step, two decades of error
    assert errors[-1] > 10 * chosen  # round-off
    assert chosen <= 10 * min(errors)


@pytest.mark.parametrize("dynamic", [False, True], ids=["static", "dynamic"])
def test_cantilever_gradient_matches_central_differences(dynamic):
    """Tip deflection w.r.t. E, nu, rho and the damping rate: one static solve, and 200
    Newmark steps of the beam swinging under a load applied at t = 0 (4 periods), damped at
    a rate of a tenth of its first mode's angular frequency."""
    scene = jaxfsi.scenes.cantilever(mesh_size=0.05, dynamic=dynamic, from_rest=True, periods=4,
                                     steps_per_period=50, damping=50.0)

    def mean_tip(params):  # [um]
        return 1e6 * jnp.mean(jaxfsi.rollout(scene, params, N_STEPS)[1].solid.probes[:, 0, 1])

    steps = {("E", 0): 1e-4, ("nu", 0): 1e-3}
    if dynamic:
        steps["rho", 0] = steps["damping", 0] = 1e-5
    grad = _checked_gradient(Compiled(mean_tip), scene.params, steps)
    if not dynamic:  # a static solve without gravity depends on neither density nor damping: exact zeros
        assert float(grad.rho[0]) == 0.0 and float(grad.damping[0]) == 0.0


def test_coupled_plate_gradient_matches_central_differences():
    """200 coupled steps of the hydrostatic plate (Wendland C2): the mean mid-span deflection
    w.r.t. the plate's E and density and the water's rho0 and c0. CG at rtol 1e-13: at the
    default 1e-10, forward and reverse mode (which solve different right-hand sides) part
    at 7e-9 (1.5e-11 at 1e-13)."""
    scene = jaxfsi.scenes.hydrostatic_plate(dx=0.1, water=1.0, kernel="wendland", rtol=1e-13)

    def mean_midspan(params):  # [um]
        return 1e6 * jnp.mean(jaxfsi.rollout(scene, params, N_STEPS)[1].solid.probes[:, 0, 1])

    steps = {("solid.E", 0): 1e-5, ("solid.rho", 0): 1e-5, ("rho0", 0): 1e-5, ("c0", 0): 1e-5}
    _checked_gradient(Compiled(mean_midspan), scene.params, steps)


def test_new_parameters_reuse_the_compiled_step():
    scene = small_tank()
    first = jaxfsi.simulate(scene, n_steps=20, progress=False)
    params = scene.params.replace(alpha=0.2)
    second = jaxfsi.simulate(scene, n_steps=20, params=params, progress=False)
    assert first.summary["compile_s"] > 0
    assert second.summary["compile_s"] == 0.0
    assert not np.allclose(np.asarray(first.final.fluid.v), np.asarray(second.final.fluid.v))
