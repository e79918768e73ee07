"""NMM elasticity against exact references: patch test, stiffness structure, CG against a
dense solve, implicit gradients against finite differences, the cantilever against
Timoshenko and Euler-Bernoulli, the oscillating plate against linear theory."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference

import jaxfsi
from jaxfsi.nmm import cg, dynamics, elastic
from jaxfsi.nmm import scene as nmm_scene
from jaxfsi.nmm import step as nmm_step
from jaxfsi.nmm.model import SolidModel
from jaxfsi.scenes.cantilever import cantilever, euler_bernoulli_period
from jaxfsi.scenes.oscillating_plate import oscillating_plate
from jaxfsi.scenes.shared import clamped_beam

E, NU = 7.0e10, 0.3


def _uniaxial_scene(order, conforming):
    """A 1 x 0.5 m plate on rollers at x = 0, pulled by sigma_xx = s at x = 1."""
    model = SolidModel(order=order, plane="stress")
    c, _ = clamped_beam(1.0, 0.5, 0.125, conforming, model)  # the cover only: rollers below
    x_node = c.mesh.nodes[c.patch_node]
    fixed = np.zeros((c.n_patches, model.dofs_per_patch), bool)
    on_axis = np.abs(x_node[:, 0]) < 1e-12
    fixed[on_axis, 0] = True
    if order == 1:
        # All gradient DOFs on the axis: a linear partition of unity reproduces the linear
        # field from the nodal DOFs alone, and the gradient DOFs carry null modes (the same
        # A on every patch moves nothing) that fixing them on one line removes, as a clamp
        # does; left in, CG meets rtol 1e-13 or not by round-off.
        fixed[on_axis, 2:6] = True
    pin = int(np.nonzero(on_axis)[0][0])
    fixed[pin, 1] = True
    s = 1.0e6
    load = nmm_scene.edge_load(c, (1, 0), (1, 0.5), lambda t: np.stack([0 * t + s, 0 * t], 1))
    probes = [(f"p{k}", p) for k, p in enumerate(np.random.default_rng(1).uniform((0, 0), (1, 0.5), (20, 2)))]
    scene = jaxfsi.make_solid_scene("uniaxial", cover=c, model=model, material=elastic.Material(
        E=E, nu=NU, rho=1.0), fixed=fixed, loads=[load], probes=probes,
        options=dynamics.SolverOptions(rtol=1e-13))
    x = np.array([p for _, p in probes])
    exact = np.stack([s / E * x[:, 0], -NU * s / E * (x[:, 1] - x_node[pin, 1])], 1)
    return scene, exact


@pytest.mark.parametrize("order", [0, 1])
@pytest.mark.parametrize("conforming", [True, False])
def test_patch_test_reproduces_a_linear_field_to_round_off(order, conforming):
    scene, exact = _uniaxial_scene(order, conforming)
    state, record = jax.jit(nmm_step.static)(scene.solid, scene.params)
    assert bool(record.info.converged)
    err = np.max(np.abs(np.asarray(record.probes) - exact)) / np.max(np.abs(exact))
    assert err < 1e-10


def _stiffness(scene):
    n, k = scene.solid.u0.shape
    model = scene.solid.structure.model

    def f(v):
        Q = scene.solid.quadrature
        return elastic.internal_force(model, scene.params, Q, v.reshape(n, k)).reshape(-1)

    return np.asarray(jax.jacfwd(f)(jnp.zeros(n * k)))


@pytest.mark.parametrize("conforming", [True, False])
def test_stiffness_symmetric_semidefinite_with_exactly_the_rigid_modes(conforming):
    scene, _ = _uniaxial_scene(0, conforming)
    K = _stiffness(scene)
    scale = np.abs(K).max()
    assert np.abs(K - K.T).max() <= 1e-13 * scale
    ev = np.linalg.eigvalsh(K) / np.linalg.eigvalsh(K)[-1]
    assert ev[0] > -1e-13
    assert np.sum(ev < 1e-10) == 3 and ev[3] > 1e-6
    # The rigid modes are in the null space.
    modes = nmm_scene.rigid_modes(scene.solid.cover, scene.solid.structure.model).reshape(3, -1)
    assert np.abs(K @ modes.T).max() <= 1e-12 * scale


def test_first_order_covers_null_space_is_rigid_modes_plus_the_linear_dependence():
    scene, _ = _uniaxial_scene(1, True)
    K = _stiffness(scene)
    n, k = scene.solid.u0.shape
    model = scene.solid.structure.model

    def m(v):
        return elastic.mass_times(model, scene.params, scene.solid.quadrature, v.reshape(n, k)).reshape(-1)

    M = np.asarray(jax.jacfwd(m)(jnp.zeros(n * k)))
    null_k = np.sum(np.linalg.eigvalsh(K) < 1e-10 * np.linalg.eigvalsh(K)[-1])
    null_m = np.sum(np.linalg.eigvalsh(M) < 1e-10 * np.linalg.eigvalsh(M)[-1])
    # Modes with zero displacement (the PU's linear dependence, e.g. A_i = B for all i)
    # have zero mass and zero strain; besides them only the three rigid modes.
    assert null_m >= 4 and null_k == null_m + 3


def test_cg_agrees_with_a_dense_solve():
    scene = cantilever(mesh_size=0.05, order=0, rtol=1e-11)
    state, record = jax.jit(nmm_step.static)(scene.solid, scene.params)
    K = _stiffness(scene)
    f = np.asarray(nmm_step.external_force(scene.solid, scene.params)).reshape(-1)
    free = np.asarray(scene.solid.free).reshape(-1) > 0
    u = np.zeros_like(f)
    u[free] = np.linalg.solve(K[np.ix_(free, free)], f[free])
    got = np.asarray(state.motion.u).reshape(-1)
    assert np.linalg.norm(got - u) <= 1e-8 * np.linalg.norm(u)
    assert bool(record.info.converged) and float(record.info.cg_residual) <= 1e-10


def test_cg_zero_and_tiny_right_hand_sides():
    def matvec(v):
        return 2.0 * v

    for dtype in (jnp.float32, jnp.float64):
        for scale in (0.0, 1e-30):
            b = jnp.full((5, 2), scale, dtype)
            x, info = cg.solve(matvec, b, lambda r: r, rtol=1e-6)
            assert np.all(np.isfinite(np.asarray(x)))
            np.testing.assert_allclose(np.asarray(x), np.asarray(b) / 2, rtol=1e-5)
            assert bool(info.converged)


def _tip(scene, params):
    _, record = nmm_step.static(scene.solid, params)
    return record.probes[0, 1]


def test_gradient_of_a_static_solve_is_implicit_and_matches_finite_differences():
    scene = cantilever(mesh_size=0.05, order=0, rtol=1e-13)
    p = scene.params

    def tip_of(E_value, nu_value):
        q = eqx.tree_at(lambda m: (m.E, m.nu), p, (jnp.atleast_1d(E_value), jnp.atleast_1d(nu_value)))
        return _tip(scene, q)

    E0, nu0 = float(p.E[0]), float(p.nu[0])
    dE, dnu = jax.jit(jax.grad(tip_of, argnums=(0, 1)))(E0, nu0)
    tip = float(tip_of(E0, nu0))
    assert float(dE) == pytest.approx(-tip / E0, rel=1e-9)  # u scales exactly as 1/E
    h = 1e-4
    fd = central_difference(lambda nu: tip_of(E0, nu), nu0, h)
    assert float(dnu) == pytest.approx(fd, rel=1e-6)


def test_cantilever_static_against_timoshenko_with_its_convergence_order():
    tips, errors = [], []
    for h in (0.05, 0.025, 0.0125):  # H/2, H/4, H/8, linear covers
        m = jaxfsi.simulate(cantilever(mesh_size=h)).summary["metrics"]
        tips.append(m["tip_deflection_m"])
        errors.append(m["tip_deflection_rel_error"])
    # Observed order from successive differences (the 2D clamped beam converges to a value
    # 0.2 % below beam theory, so the error against Timoshenko levels off there).
    order = np.log2((tips[1] - tips[0]) / (tips[2] - tips[1]))
    assert errors[-1] < 0.01 and order >= 1.0
    nonconforming = jaxfsi.simulate(cantilever(mesh_size=0.025, conforming=False)).summary
    assert nonconforming["metrics"]["tip_deflection_rel_error"] < 0.02


def test_cantilever_period_and_newmark_energy_over_ten_periods():
    summary = jaxfsi.simulate(cantilever(mesh_size=0.05, dynamic=True, steps_per_period=25)).summary
    m = summary["metrics"]
    assert m["period_rel_error"] < 0.03
    assert m["energy_drift_rel"] < 1e-3
    assert summary["cg_converged"]


def test_oscillating_plate_period_of_gray_monaghan_swift():
    m = jaxfsi.simulate(oscillating_plate(periods=2, steps_per_period=30)).summary["metrics"]
    assert m["period_ref_s"] == pytest.approx(0.254, abs=1e-3)
    assert m["period_rel_error"] < 0.03


@pytest.mark.parametrize("young", [1e3, 2e11])
def test_soft_and_stiff_solids_converge_and_scale_as_one_over_e(young):
    m = jaxfsi.simulate(cantilever(E=young, load=young * 1e-8, mesh_size=0.05)).summary
    assert m["cg_converged"] and m["finite"]
    assert m["metrics"]["tip_deflection_rel_error"] < 0.02


def test_nearly_incompressible_plane_strain_reports_its_locking():
    errors = {}
    for order in (0, 1):
        s = jaxfsi.simulate(cantilever(nu=0.499, plane="strain", mesh_size=0.025, order=order)).summary
        assert np.isfinite(s["metrics"]["tip_deflection_m"])
        errors[order] = s["metrics"]["tip_deflection_rel_error"]
    # Constant covers (CST) lock: far stiffer than the beam; linear covers much less so.
    assert errors[0] > 0.5 and errors[1] < errors[0]


def test_bad_material_and_free_bodies_are_refused():
    with pytest.raises(ValueError, match="Poisson"):
        elastic.Material(E=1e9, nu=0.5, rho=1000)
    with pytest.raises(ValueError, match="Young"):
        elastic.Material(E=0.0, nu=0.3, rho=1000)
    scene = cantilever(mesh_size=0.05)
    with pytest.raises(ValueError, match="free to move"):
        jaxfsi.make_solid_scene("free", cover=scene.solid.cover, model=scene.solid.structure.model,
                                 material=scene.params, fixed=np.zeros(scene.solid.u0.shape, bool))


def test_cli_runs_a_solid_scene_and_writes_the_contract(tmp_path):
    import json

    from jaxfsi import cli

    args = ["run", "cantilever", "--x64", "--dx", "0.05", "--out", str(tmp_path), "--no-progress"]
    assert cli.main(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("scene", "precision", "n_fluid", "n_virtual", "n_patches", "n_elements", "n_steps", "dt_s",
                "t_end_s", "compile_s", "run_s", "particle_steps_per_s", "finite", "metrics", "series"):
        assert key in summary
    for key in ("tip_deflection_m", "tip_deflection_ref_m", "tip_deflection_rel_error", "cg_iterations_max",
                "cg_residual_max"):
        assert key in summary["metrics"]
    assert set(summary["series"]["tip"]) == {"t", "ux", "uy"}
    assert summary["n_patches"] > 0 and summary["metrics"]["tip_deflection_rel_error"] < 0.01
    assert (tmp_path / "deformed.png").stat().st_size > 0


def _point_loaded(base, **kw):
    """The cantilever's cover and clamp with a point load at the tip."""
    return jaxfsi.make_solid_scene(
        "point-loaded", cover=base.solid.cover, model=base.solid.structure.model, material=base.params,
        fixed=~np.asarray(base.solid.free, bool),
        loads=[(np.asarray([[1.0, 0.05]]), np.asarray([[0.0, -1e3]]))],
        probes=[("tip", (1.0, 0.05))], **kw)


def test_spare_capacity_is_masked_and_changes_nothing():
    base = cantilever(mesh_size=0.05, order=0)
    spare = _point_loaded(base, spare_patches=7, spare_elements=5)
    plain = _point_loaded(base)
    s_state, s_rec = jax.jit(nmm_step.static)(spare.solid, spare.params)
    p_state, p_rec = jax.jit(nmm_step.static)(plain.solid, plain.params)
    assert s_state.motion.u.shape[0] == p_state.motion.u.shape[0] + 7
    np.testing.assert_allclose(np.asarray(s_rec.probes), np.asarray(p_rec.probes), rtol=1e-9)
    assert np.all(np.asarray(s_state.motion.u)[-7:] == 0)


def test_shi_static_mode_marches_to_the_static_solution():
    base = cantilever(mesh_size=0.05, order=0)
    static = _point_loaded(base)
    _, reference = jax.jit(nmm_step.static)(static.solid, static.params)
    scheme = dynamics.Newmark(0.5, 1.0, velocity_factor=0.0)  # Shi's DDA, velocities reset
    dda = _point_loaded(base, scheme=scheme, dt=0.1, t_end=2.0)
    state, records = jax.jit(lambda s, p: jaxfsi.rollout(s, p, 20, chunk=5))(dda, dda.params)
    tips = np.asarray(records.solid.probes[:, 0, 1])
    assert np.all(np.diff(np.abs(tips)) >= -1e-18)  # monotone approach, no overshoot
    assert tips[-1] == pytest.approx(float(reference.probes[0, 1]), rel=1e-6)


def test_stress_recovery_at_a_point_against_beam_theory():
    scene = cantilever(mesh_size=0.0125)
    state, _ = jax.jit(nmm_step.static)(scene.solid, scene.params)
    x, y = 0.5, 0.075  # mid-span, a quarter height above the neutral axis
    solid = scene.solid
    sigma = elastic.stress(solid.structure.model, scene.params, elastic.probe(solid.cover, [[x, y]]),
                           state.motion.u)
    load, height = 1.0e3, 0.1
    beam = load * (1.0 - x) * (y - height / 2) / (height ** 3 / 12)  # M y / I, tension on top
    assert float(sigma[0, 0, 0]) == pytest.approx(beam, rel=0.02)


def test_csm3_first_swing_follows_the_turek_hron_reference():
    from jaxfsi import reference
    from jaxfsi.scenes.csm3_beam import csm3_beam

    scene = csm3_beam(t_end=0.6)
    state, records = jax.jit(lambda s, p: jaxfsi.rollout(s, p, 120, chunk=20))(scene, scene.params)
    t, uy = np.asarray(records.t), np.asarray(records.solid.probes[:, 0, 1])
    ref = reference.turek_hron_csm3()
    window = ref["t_s"] <= 0.6
    r_t, r_uy = ref["t_s"][window], ref["uy_m"][window]
    # The first (deepest) swing: its depth and its time within 5 %; large rotation and
    # all (the tip drops 0.13 m on a 0.35 m beam).
    assert uy.min() == pytest.approx(r_uy.min(), rel=0.05)
    assert t[np.argmin(uy)] == pytest.approx(r_t[np.argmin(r_uy)], rel=0.05)
    assert float(np.max(records.solid.info.newton_residual)) < 1e-6
    # its summary over a run shorter than the benchmark's window: the run's second half
    from jaxfsi.scenes.csm3_beam import metrics

    solid = records.solid
    out, _ = metrics(10.0)(scene, {"t": t, "tip": np.asarray(solid.probes[:, 0]),
                                    "newton_residual": np.asarray(solid.info.newton_residual)}, state, [])
    assert out["window_s"] == pytest.approx([0.5 * t[-1], t[-1]]) and np.isfinite(out["tip_uy_mean_m"])


def _two_level_condition_number(scene):
    """kappa of the two-level preconditioned stiffness on the free DOFs (dense, small)."""
    solid = scene.solid
    S = dynamics.system(solid.discretisation, scene.params, solid.u0, dynamics.Inertia())
    matvec, precondition = dynamics.operator(S, solid.discretisation)
    n, k = scene.solid.u0.shape
    free = np.asarray(scene.solid.free).reshape(-1) > 0

    def dense(fn):
        columns = jax.vmap(lambda e: fn(e.reshape(n, k)).reshape(-1))(jnp.eye(n * k))
        return np.asarray(columns)[np.ix_(free, free)]

    A, B = dense(matvec), dense(precondition)
    w, V = np.linalg.eigh(0.5 * (B + B.T))
    assert w.min() > 0  # the preconditioner is SPD on the free DOFs
    L = V * np.sqrt(w)
    ev = np.linalg.eigvalsh(L.T @ A @ L)
    return ev[-1] / ev[0]


def test_linear_cover_coarse_space_needs_its_linear_gradient_modes():
    # A_i linear over an aggregate with d_i = 0 gives the field sum_i w_i A_i (x - x_i), the
    # interpolation error of a quadratic: near-null. The coarse space carries these modes.
    scene = cantilever(mesh_size=0.05, order=1)
    full = _two_level_condition_number(scene)
    agg = scene.solid.aggregates
    without = eqx.tree_at(lambda s: s.solid.aggregates, scene,
                          eqx.tree_at(lambda a: a.modes, agg, agg.modes[:, :, :7]))
    assert full < 100 and _two_level_condition_number(without) > 1e3


@pytest.mark.parametrize("order", [0, 1])
def test_element_matrix_forces_equal_the_quadrature_forces(order):
    import dataclasses

    scene = cantilever(mesh_size=0.05, order=order)
    m = dataclasses.replace(scene.solid.structure.model, damping=True)
    p, Q = scene.params.replace(damping=3.0), scene.solid.quadrature
    D = dataclasses.replace(scene.solid.discretisation, model=m)
    u, v = jax.random.normal(jax.random.key(0), (2,) + scene.solid.u0.shape) * 1e-4
    f = nmm_step.external_force(scene.solid, p)

    @jax.jit
    def both(u, v):
        S = dynamics.system(D, p, scene.solid.u0, dynamics.Inertia(1e6), keep_parts=True)
        f_int, m_times, c_times = dynamics.forces(D, p, None, S)
        state = dynamics.Motion(u, v, jnp.zeros_like(u))
        return ((f_int(u), m_times(v), c_times(v), dynamics.energy(D, p, state, f, None, S)),
                (elastic.internal_force(m, p, Q, u), elastic.mass_times(m, p, Q, v),
                 3.0 * elastic.mass_times(m, p, Q, v), dynamics.energy(D, p, state, f)))

    by_matrices, by_quadrature = both(u, v)
    for a, b in zip(by_matrices, by_quadrature):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * float(jnp.abs(b).max()))


def _guessing(scene, recycle, dense_max_dofs=0):
    import dataclasses

    S = scene.solid.structure
    options = dataclasses.replace(S.options, recycle=recycle, dense_max_dofs=dense_max_dofs)
    solid = dataclasses.replace(scene.solid, structure=dataclasses.replace(S, options=options))
    return dataclasses.replace(scene, solid=solid)


def _final_tip(scene):
    def run(E_value):
        params = eqx.tree_at(lambda m: m.E, scene.params, jnp.atleast_1d(E_value))
        _, rec = jaxfsi.rollout(scene, params, 50, chunk=10)
        return rec.solid.probes[-1, 0, 1], rec.solid

    return run


@pytest.mark.parametrize("guess", ["recycled", "dense inverse"])
def test_guesses_change_the_cost_not_the_answer_nor_its_gradient(guess):
    """A recycled basis or the dense inverse of a small linear system (one product a step)
    as CG's first guess: the same run and gradient as plain CG, for fewer iterations."""
    base = cantilever(mesh_size=0.05, order=0, dynamic=True, steps_per_period=25)
    E0 = float(base.params.E[0])
    guessed = _guessing(base, 8) if guess == "recycled" else _guessing(base, 0, dense_max_dofs=10**4)
    runs = [jax.jit(jax.value_and_grad(_final_tip(scene), has_aux=True))(E0)
            for scene in (_guessing(base, 0), guessed)]
    (_, plain), g_plain = runs[0]
    (_, fast), g_fast = runs[1]
    assert bool(np.all(fast.info.converged)) and bool(np.all(plain.info.converged))
    np.testing.assert_allclose(np.asarray(fast.probes), np.asarray(plain.probes), rtol=1e-7,
                               atol=1e-7 * float(np.abs(plain.probes).max()))
    assert float(g_fast) == pytest.approx(float(g_plain), rel=1e-6)
    assert int(np.sum(fast.info.cg_iterations)) < 0.9 * int(np.sum(plain.info.cg_iterations))
    tip = jax.jit(lambda E_value: _final_tip(guessed)(E_value)[0])
    h = 1e-4 * E0
    fd = central_difference(tip, E0, h)
    assert float(g_fast) == pytest.approx(fd, rel=1e-4)


def test_mass_proportional_damping_decays_at_half_its_rate_and_balances_the_energy():
    """C = a M damps every mode as exp(-a t / 2): the damped beam's swing over the undamped
    one's at each of three troughs, against that envelope (to 1 %: average acceleration
    errs by (omega dt)^2 / 4 = 0.4 % at 50 steps a period); and average acceleration's
    discrete balance E_n = E_0 - sum du . C (v0 + v1) / 2, to round-off."""
    period = euler_bernoulli_period(1.0, 0.1, 2.0e11, 7850.0)
    rate = 0.05 * 2 * np.pi / period  # [1/s]
    runs = {}
    for damping in (None, rate):
        scene = cantilever(mesh_size=0.05, dynamic=True, steps_per_period=50, periods=3, damping=damping)
        p, solid, dt = scene.params, scene.solid, jnp.asarray(scene.dt)
        constants = jax.jit(nmm_step.init)(solid, p, dt)
        _, _, c_times = dynamics.forces(solid.discretisation, p, None, constants.system)

        def body(carry, _, solid=solid, p=p, dt=dt, constants=constants, c_times=c_times):
            state, t = carry
            new, rec = nmm_step.step(solid, p, constants, state, t + dt, dt)
            old, now = state.motion, new.motion
            lost = 0.0 if c_times is None else jnp.sum((now.u - old.u) * c_times(0.5 * (old.v + now.v)))
            return (new, t + dt), (rec.probes[0, 1], rec.energy, lost)

        state = jax.jit(nmm_step.initial_state)(solid, p, dt)
        zero = jnp.zeros_like(solid.u0)
        e0 = dynamics.energy(solid.discretisation, p, state.motion, zero)
        run = jax.jit(lambda s, body=body, dt=dt: jax.lax.scan(body, (s, 0 * dt), None, 150)[1])
        runs[damping] = (e0, *run(state))
    _, free_tip, _, _ = runs[None]
    e0, tip, energy, lost = runs[rate]
    t = period / 50 * np.arange(1, 151)
    for k in (1, 2, 3):  # the troughs near t = k T
        window = slice(50 * k - 12, 50 * k + 12)
        ratio = np.min(np.asarray(tip)[window]) / np.min(np.asarray(free_tip)[window])
        t_k = t[window][np.argmin(np.asarray(tip)[window])]
        assert ratio == pytest.approx(np.exp(-0.5 * rate * t_k), rel=0.01)
    balance = np.asarray(energy) + np.cumsum(np.asarray(lost))
    assert float(energy[-1]) < 0.5 * float(e0)
    np.testing.assert_allclose(balance, float(e0), rtol=1e-8)
