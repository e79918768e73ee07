"""Purpose-built steps: each the physics of one kind of scene written out by hand from
jaxfsi's building blocks, with nothing that kind of scene does not use. They are the
"pruned path" that ``benchmarks/pruning.py`` times the general step builder against,
and they reproduce the builder's run to
round-off (``tests/test_benchmarks.py``), so the two do the same work.

- :func:`fluid_rollout`: weakly compressible SPH between rigid dummy-particle walls (the
  dam break): neighbour list refreshed, rates (eqs. 5-6) with delta-SPH, kick-drift-kick
  leapfrog, the keep-out constraint, Shepard's density every ``shepard_every`` steps, the
  guards every fluid run needs (jaxfsi's: particles that leave the domain, their density
  bounds or move too far excluded; non-finite values flagged; ``guards=False`` leaves
  them out, to measure them) and the scene's observers. Left out: the coupling's hooks,
  the neighbour overflow's step, the generic integrator and wall-model plumbing.
- :func:`solid_rollout`: a linear elastic NMM solid under constant loads (the dynamic
  cantilever): Newmark's predictor, one CG solve of the run's Newmark system (the same
  operator, preconditioner and tolerance as the builder's), the update, the probes and the
  energy. Left out: the Newton loop, cracks and contact, a fluid's loads, added mass and
  impedance, loads that vary in time.
"""

import jax
import jax.numpy as jnp

from jaxfsi.nmm import cg, dynamics, elastic
from jaxfsi.nmm import step as nmm_step
from jaxfsi.sph import eos, fluid, integrators, neighbors, walls
from jaxfsi.sph import step as sph_step


def fluid_rollout(scene, n_steps, guards=True):
    """``run(state) -> ((x, v, rho), records)``: n_steps of the rigid-wall SPH step from
    a :func:`jaxfsi.initial_state`; ``records`` the scene's observers a step.
    ``guards``: the exclusion of particles that leave the domain, their density bounds or
    move too far, and the non-finite flags (jaxfsi's, which every fluid run needs; False:
    none, every particle active throughout, a mask the compiler folds away)."""
    S, params = scene.fluid.structure, scene.params
    if not (isinstance(S.integrator, integrators.Leapfrog) and S.n_wall and scene.solid is None
            and not S.walls.surface):
        raise ValueError("the purpose-built fluid step is the dam break's: leapfrog, rigid dummy-particle "
                         "walls")
    nf, dt, h, kernel = S.n_fluid, jnp.asarray(scene.dt, scene.fluid.x.dtype), S.h, S.kernel
    m_f = params.rho0 * scene.fluid.volume

    def run(state):
        wall = state.wall
        def particles(x, v, rho, on, nbr):  # on: the active fluid rows
            p = eos.pressure(rho, params.rho0, params.c0)
            p_w = S.walls.pressure(kernel, h, params, wall, x, p, rho, on, nbr.idx[nf:], acceleration=wall.a)
            rho_w = S.walls.density(params, p_w)
            cat, zero = jnp.concatenate, jnp.zeros_like(p)
            return fluid.Particles(cat([x, wall.x]), cat([v, wall.v]), cat([rho, rho_w]), cat([p, p_w]),
                                   cat([m_f, rho_w * wall.size]), cat([on, wall.size > 0]),
                                   cat([0.0 * x, wall.normal]), jnp.zeros(nf + S.n_wall, p.dtype),
                                   cat([zero, wall.depth]), cat([zero, wall.reach]))

        def step(carry, _):
            x0, v0, rho0, dv, drho, on, nbr, status, k = carry
            on = on if guards else jnp.ones(nf, bool)  # unguarded: a constant the compiler folds
            v_half, rho_half = v0 + 0.5 * dt * dv, rho0 + 0.5 * dt * drho  # kick, drift
            x = x0 + dt * v_half
            nbr = neighbors.update(S.spec, nbr, jnp.concatenate([x, wall.x]),
                                   jnp.concatenate([on, wall.size > 0]), nf)
            P = particles(x, v_half + 0.5 * dt * dv, rho_half + 0.5 * dt * drho, on, nbr)  # predicted
            out = fluid.rates(kernel, h, params, P, nbr.idx[:nf], nbr.idx[nf:], delta_sph=S.delta_sph,
                              artificial_viscosity=S.artificial_viscosity,
                              laminar_viscosity=S.laminar_viscosity, surface_walls=False, spacing=S.dx)
            dv, drho = out.dv, out.drho
            v, rho = v_half + 0.5 * dt * dv, rho_half + 0.5 * dt * drho  # kick
            s, row = out.crossing
            x, v, _ = walls.keep_out(x, v, wall, s, row, 1e-3 * S.dx)
            if S.shepard_every:
                def shepard(r):
                    return fluid.shepard_density(kernel, h, particles(x, v, r, on, nbr), nbr.idx[:nf])

                rho = jax.lax.cond((k + 1) % S.shepard_every == 0, shepard, lambda r: r, rho)
            if guards:
                old = sph_step.FluidState(x0, v0, rho0, on, None, None, nbr)
                new = sph_step.FluidState(x, v, rho, on, dv, drho, nbr)
                new, status = sph_step.guard(S, params, old, new, status, k + 1)
                x, v, rho, on = new.x, new.v, new.rho, new.active
            p = eos.pressure(rho, params.rho0, params.c0)
            record = {name: obs(kernel, h, params, x, v, rho, p, on) for name, obs in S.observers}
            return (x, v, rho, dv, drho, on, nbr, status, k + 1), record

        f = state.fluid
        start = (f.x, f.v, f.rho, f.dv_dt, f.drho_dt, f.active, f.neighbors, state.status, state.step)
        end, records = jax.lax.scan(step, start, None, length=n_steps)
        return end[:3], records

    return run


def solid_rollout(scene, n_steps):
    """``run(state) -> ((u, v, a), (probes, energy, cg info))``: n_steps of the linear
    Newmark step from a :func:`jaxfsi.initial_state` (its loads and system built once, as
    a builder's run does)."""
    solid, params = scene.solid, scene.params
    S = solid.structure
    if not (S.model.kinematics.linear and S.scheme is not None and solid.fracture is None
            and not S.load_ramp and not S.ground[0] and not S.model.damping):
        raise ValueError("the purpose-built solid step is linear, undamped, dynamic, uncracked, "
                         "under constant loads")
    dt = jnp.asarray(scene.dt, solid.u0.dtype)
    beta, gamma, free, elements = S.scheme.beta, S.scheme.gamma, solid.free, solid.elements
    c = 1.0 / (beta * dt * dt)

    def norm(x):
        return jnp.sqrt(jnp.sum(jax.lax.stop_gradient(x) ** 2))

    def run(state):
        f = nmm_step.external_force(solid, params)
        system = nmm_step.newmark_system(solid, params, dt)
        matvec, precondition = dynamics.operator(system, solid.discretisation)
        lumped = nmm_step.lumped_mass(solid, params)

        def K(u):
            return elastic.apply_elements(system.K, elements, u)

        def M(a):
            return lumped * a if system.M is None else elastic.apply_elements(system.M, elements, a)

        def step(carry, _):
            u, v, a = carry
            pred = u + dt * v + dt * dt * (0.5 - beta) * a
            start = free * (pred + beta * dt * dt * a) + (1 - free) * u
            inertia, internal = M(a), K(start)
            b = -free * (inertia + internal - f)
            atol = S.options.rtol * jnp.maximum(norm(free * f) + norm(free * internal) + norm(free * inertia),
                                                norm(b))
            du, info = cg.solve(matvec, b, precondition, rtol=S.options.rtol, atol=S.options.atol + atol,
                                max_iter=S.options.max_iter)
            u1 = start + free * du
            a1 = free * c * (u1 - pred)
            v1 = free * (v + dt * ((1 - gamma) * a + gamma * a1))
            energy = jnp.sum(0.5 * v1 * M(v1) + (0.5 * K(u1) - f) * u1)
            return (u1, v1, a1), (elastic.displacement(S.model, solid.probes, u1), energy, info)

        s = state.solid.motion
        return jax.lax.scan(step, (s.u, s.v, s.a), None, length=n_steps)

    return run
