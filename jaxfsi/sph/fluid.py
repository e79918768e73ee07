"""WCSPH rates of the fluid particles: continuity (eq. 5) and momentum (eq. 6).

Particles are stored as one set of ``n`` rows, fluid first (``n_fluid`` rows) then wall
particles; neighbour rows are padded with the index ``n``, which every gather below maps
to an inert padding row. Wall particles enter as SPH neighbours with the pressure,
density and velocity that the wall model gives them (``sph/walls.py``).
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .kernels import AbstractKernel, safe_hypot


class Particles(NamedTuple):
    """Per-particle fields of all n rows (fluid then wall), SI units.

    x (n, 2) [m]; v (n, 2) [m/s]; rho (n,) [kg/m^3]; p (n,) [Pa]; m (n,) [kg] (0 for
    boundary pieces); active (n,) bool; is_fluid (n,) bool; normal (n, 2) of wall
    particles, length (n,) [m] of boundary pieces (virtual particles), depth (n,) [m] of
    wall particles below the wall face (0 elsewhere), reach (n,) [m] of wall particles: a
    fluid particle more than that behind the face is not their neighbour (``WallState``).
    """

    x: jax.Array
    v: jax.Array
    rho: jax.Array
    p: jax.Array
    m: jax.Array
    active: jax.Array
    is_fluid: jax.Array
    normal: jax.Array
    length: jax.Array
    depth: jax.Array
    reach: jax.Array


def pad(a, value):
    """Append one padding row (the target of padded neighbour indices)."""
    fill = jnp.full((1,) + a.shape[1:], value, a.dtype)
    return jnp.concatenate([a, fill])


class Pairs(NamedTuple):
    """The pairs (i, idx[i, k]) of some rows, with the neighbour fields gathered once.

    Every field is a (rows, K) array: vectors travel as their x and y components (on the
    CPU, arithmetic on a trailing axis of length 2 does not vectorise). dx, dy = x_i - x_j
    [m], r [m], valid (a listed, active neighbour within the support, and for a wall
    neighbour, on its face's side within its reach), and per neighbour: vx, vy, rho, p, m,
    is_fluid, nx, ny (normal), length, depth.
    """

    dx: jax.Array
    dy: jax.Array
    r: jax.Array
    valid: jax.Array
    vx: jax.Array
    vy: jax.Array
    rho: jax.Array
    p: jax.Array
    m: jax.Array
    is_fluid: jax.Array
    nx: jax.Array
    ny: jax.Array
    length: jax.Array
    depth: jax.Array


def gather_pairs(x_rows, idx, particles: Particles, r_cut) -> Pairs:
    """Pairs from rows at ``x_rows`` to their listed neighbours ``idx`` among ``particles``
    (one gather per scalar field; the padding row is inert: inactive, unit density).
    ``is_fluid`` is true for active fluid neighbours only."""
    P = particles

    def take(a, fill=0.0):
        return pad(a, fill)[idx]

    dx, dy = x_rows[:, 0, None] - take(P.x[:, 0]), x_rows[:, 1, None] - take(P.x[:, 1])
    nx, ny, depth = take(P.normal[:, 0]), take(P.normal[:, 1]), take(P.depth)
    kind = take(jnp.where(P.active, jnp.where(P.is_fluid, 1, 2), 0).astype(jnp.int8), 0)  # one gather
    is_fluid = kind == 1
    r = safe_hypot(dx, dy)
    behind = depth - (dx * nx + dy * ny)  # depth - height over the face
    valid = (kind > 0) & (r < r_cut) & (is_fluid | (behind < take(P.reach)))
    return Pairs(dx, dy, r, valid, take(P.v[:, 0]), take(P.v[:, 1]), take(P.rho, 1.0), take(P.p),
                 take(P.m), is_fluid, nx, ny, take(P.length), depth)


def wall_faces(dx, dy, nx, ny, depth, candidate, spacing):
    """Where fluid particles stand against the faces of their wall neighbours, from the
    pair offsets (dx, dy) = x_i - x_w [m] and the faces' normals (nx, ny): ``behind``
    [m], how far a particle is behind the face (depth - (x_i - x_w) . n; > 0: it crossed),
    ``along2`` [m^2], its squared distance along the face, and ``face``: the ``candidate``
    pairs whose wall particle is in the first layer (depth below ``spacing``) with a
    crossing below half a spacing (a step's overshoot; deeper is beside a convex corner
    of the body, in front of another face)."""
    height = dx * nx + dy * ny
    along2 = dx * dx + dy * dy - height**2
    behind = depth - height
    return behind, along2, candidate & (depth < spacing) & (behind < 0.5 * spacing)


def deepest_crossing(behind, along2, face, spacing, idx, n_fluid, n_wall):
    """``(s (nf,) [m], row (nf,))``: each row's deepest crossing of a face within a spacing
    along it (-inf: no face) and the wall row of that face (among the neighbour rows
    ``idx``, wall rows from ``n_fluid``; n_wall where s <= 0)."""
    crossed = jnp.where(face & (along2 < spacing**2), behind, -jnp.inf)
    s = jnp.max(crossed, axis=1)
    # Two plain reductions (an argmax is not vectorised on the CPU): the lowest such row.
    deepest = jnp.min(jnp.where(crossed == s[:, None], idx, n_fluid + n_wall), axis=1)
    return s, jnp.where(s > 0, deepest - n_fluid, n_wall)


class Rates(NamedTuple):
    """dv_dt (nf, 2) [m/s^2], drho_dt (nf,) [kg/m^3/s]; reaction (n_wall, 2) [N/m] or None;
    crossing: ``(s, row)`` of :func:`deepest_crossing` at these positions, or None."""

    dv: jax.Array
    drho: jax.Array
    reaction: jax.Array | None = None
    crossing: tuple[jax.Array, jax.Array] | None = None


def rates(kernel: AbstractKernel, h, params, particles: Particles, idx, *, delta_sph: bool,
          surface_walls: bool, spacing: float | None, reactions: bool = False,
          artificial_viscosity: bool = True) -> Rates:
    """Time derivatives of the first ``idx.shape[0]`` (fluid) rows, a :class:`Rates`:
    - continuity, eq. (5): ``drho_i/dt = rho_i sum_j (m_j / rho_j) v_ij . grad_i W_ij``;
    - momentum, eq. (6) with sigma = -p I: ``-sum_j m_j (p_i + p_j)/(rho_i rho_j) grad_i W_ij``,
      plus Monaghan's artificial viscosity ``Pi_ij = -alpha c0 mu_ij / rho_ij`` (approaching
      pairs only; not traced without ``artificial_viscosity``), the laminar viscosity of
      Morris et al. (1997) and gravity;
    - with ``delta_sph``, the density diffusion of Molteni & Colagrossi (2009) between fluid
      pairs, ``delta h c0 sum_j V_j psi_ij . grad_i W_ij``, with the hydrostatic part of the
      density difference removed (Fourtakas et al. 2019) so a resting column stays at rest;
    - with ``surface_walls``, boundary pieces b (virtual particles) add the boundary
      integrals the truncated kernel leaves out, ``(p_b + p_i)/rho_i W_ib n_b l_b`` to the
      acceleration and ``rho_i W_ib (v_b - v_i) . n_b l_b`` to the density rate, and both
      sums are renormalised by the kernel completeness gamma_i = sum_j V_j W_ij
      (Ferrand et al. 2013);
    - a wall-contact backstop: a fluid particle that has crossed a wall face by s (measured
      from the first layer of wall particles, within ``spacing`` [m] along the face, s below
      half a spacing) is pushed back along the wall normal with ``2 c0^2 s / spacing^2``; it
      never acts on a particle on the fluid side, so it changes nothing until the SPH wall
      lets one through (``spacing=None``: a scene without walls, no backstop traced);
      its pairs also give ``crossing``, what :func:`jaxfsi.sph.walls.keep_out` needs.

    With ``reactions``, also the reaction (n_wall, 2) [N/m] on each wall row: minus the sum
    of the forces it exerts on its fluid neighbours, m_i times their share of the
    acceleration (the momentum the fluid gains from the wall, to round-off).
    """
    nf = idx.shape[0]
    P = particles
    q = gather_pairs(P.x[:nf], idx, P, kernel.support * h)
    f = jnp.where(q.valid, kernel.f(q.r, h), 0.0)
    gx, gy = f * q.dx, f * q.dy  # grad_i W_ij
    r2 = q.r**2
    eta2 = 0.01 * h**2

    rho_i, p_i = P.rho[:nf, None], P.p[:nf, None]
    vx, vy = P.v[:nf, 0, None] - q.vx, P.v[:nf, 1, None] - q.vy  # v_ij
    vol_j = q.m / q.rho

    terms = {"continuity": rho_i * vol_j * (vx * gx + vy * gy)}  # eq. (5)
    scalar = q.m * (p_i + q.p) / (rho_i * q.rho)
    if artificial_viscosity:
        with jax.named_scope("artificial_viscosity"):
            v_dot_x = vx * q.dx + vy * q.dy
            mu = h * v_dot_x / (r2 + eta2)
            viscous = jnp.where(v_dot_x < 0, -params.alpha * params.c0 * mu / (0.5 * (rho_i + q.rho)), 0.0)
            scalar = scalar + q.m * viscous
    # Morris: x_ij . grad W = f r^2 <= 0, so the laminar term damps the relative velocity.
    laminar = q.m * 4.0 * params.nu * f * r2 / ((rho_i + q.rho) * (r2 + eta2))
    ax, ay = -scalar * gx + laminar * vx, -scalar * gy + laminar * vy  # eq. (6)
    backstop, crossing = 0.0, None
    if spacing is not None:
        behind, along2, face = wall_faces(q.dx, q.dy, q.nx, q.ny, q.depth, q.valid & ~q.is_fluid, spacing)
        crossing = deepest_crossing(behind, along2, face, spacing, idx, nf, P.x.shape[0] - nf)
        crossed = jnp.where(face, jnp.maximum(behind, 0.0), 0.0)
        hat = jnp.maximum(1.0 - along2 / spacing**2, 0.0)
        backstop = 2.0 * params.c0**2 / spacing**2 * crossed * hat  # along the normal
        ax, ay = ax + backstop * q.nx, ay + backstop * q.ny
    terms.update(ax=ax, ay=ay)
    if delta_sph:
        with jax.named_scope("delta_sph"):
            hydro = -params.rho0 * (params.gravity[0] * q.dx + params.gravity[1] * q.dy) / params.c0**2
            psi = 2.0 * (q.rho - rho_i - hydro) * (-f * r2) / (r2 + eta2)
            terms["diffusion"] = jnp.where(q.is_fluid, params.delta * h * params.c0 * vol_j * psi, 0.0)
    push = gamma = None
    if surface_walls:
        w = jnp.where(q.valid, kernel.w(q.r, h), 0.0)
        wl = jnp.where(q.is_fluid, 0.0, w * q.length)
        push = (q.p + p_i) / rho_i * wl  # along the normal
        terms.update(push_x=push * q.nx, push_y=push * q.ny, flux=-rho_i * wl * (vx * q.nx + vy * q.ny),
                     completeness=jnp.where(q.is_fluid, vol_j * w, 0.0))
    sums = {name: jnp.sum(t, axis=1) for name, t in terms.items()}

    drho, dv = sums["continuity"], jnp.stack([sums["ax"], sums["ay"]], axis=1)
    if delta_sph:
        drho = drho + sums["diffusion"]
    if surface_walls:
        w0 = kernel.w(jnp.zeros((), q.r.dtype), h)
        gamma = P.m[:nf] / P.rho[:nf] * w0 + sums["completeness"]
        dv = (dv + jnp.stack([sums["push_x"], sums["push_y"]], axis=1)) / gamma[:, None]
        drho = (drho + sums["flux"]) / gamma
    reaction = _wall_reactions(P, q, idx, (ax, ay), push, backstop, gamma) if reactions else None
    return Rates(dv + params.gravity, drho, reaction, crossing)


def _wall_reactions(P: Particles, q: Pairs, idx, accelerations, push, backstop, gamma):
    """The reaction (n_wall, 2) [N/m] on each wall row: the wall's share of m_i dv_i, pair
    by pair, with the opposite sign: m_i (push + backstop) / gamma_i for boundary pieces
    (``push`` given: dv is renormalised by gamma), m_i times the pair's momentum terms
    (``accelerations``: pressure, viscosity, backstop) for volume particles."""
    nf = idx.shape[0]
    wall_pair = q.valid & ~q.is_fluid
    if push is not None:
        scale = (P.m[:nf] / gamma)[:, None]
        ox, oy = (scale * jnp.where(wall_pair, (push + backstop) * n, 0.0) for n in (q.nx, q.ny))
    else:
        ox, oy = (P.m[:nf, None] * jnp.where(wall_pair, a, 0.0) for a in accelerations)
    n_wall = P.x.shape[0] - nf
    rows = jnp.where(wall_pair, idx - nf, n_wall)  # n_wall: dropped
    on_fluid = jnp.stack([ox, oy], axis=-1)
    return jnp.zeros((n_wall + 1, 2), on_fluid.dtype).at[rows].add(-on_fluid)[:n_wall]


def shepard_density(kernel: AbstractKernel, h, particles: Particles, idx):
    """Particle-regularised density of the fluid rows (Liu, Xie & Liu 2005, zeroth order).

    ``rho_i = sum_j m_j W_ij / sum_j (m_j / rho_j) W_ij`` over fluid neighbours and i
    itself; the normalisation keeps free-surface particles at their own density level.
    """
    nf = idx.shape[0]
    P = particles
    q = gather_pairs(P.x[:nf], idx, P, kernel.support * h)
    w = jnp.where(q.valid & q.is_fluid, kernel.w(q.r, h), 0.0)
    w0 = kernel.w(jnp.zeros((), q.r.dtype), h)
    num = P.m[:nf] * w0 + jnp.sum(q.m * w, axis=1)
    den = P.m[:nf] / P.rho[:nf] * w0 + jnp.sum(q.m / q.rho * w, axis=1)
    return num / den


def interpolate_pressure(kernel: AbstractKernel, h, params, points, x_f, p_f, rho_f, active_f,
                         *, hydrostatic: bool, idx=None, acceleration=None, faces=None):
    """Pressure at ``points`` (m, 2) [m] from the fluid particles around them.

    Eq. (9) of the paper: ``P = sum_j P_j W_ij / sum_j W_ij``. With ``hydrostatic`` the
    term ``rho_j (g - a) . (x_i - x_j)`` of Adami, Hu & Adams (2012, eq. 27) is added
    for a point at a wall accelerating with ``a`` (m, 2). With ``idx`` (m, K) only the
    listed neighbours (indices into the fluid rows, padded with n_fluid or more) are
    used; without it, all fluid particles (brute force, for a few probe points). With
    ``faces`` = (normal (m, 2), depth (m,), reach (m,)) of wall points, a fluid particle
    more than ``reach`` behind a point's face is left out (it is on the solid's other side).
    Returns ``(p (m,) [Pa], sum_w (m,) [1/m^2])``; p = 0 where no fluid is near.
    """
    n = x_f.shape[0]
    if idx is None:
        dx, dy = points[:, 0, None] - x_f[None, :, 0], points[:, 1, None] - x_f[None, :, 1]
        p_j, rho_j = jnp.broadcast_to(p_f, dx.shape), jnp.broadcast_to(rho_f, dx.shape)
        ok = jnp.broadcast_to(active_f, dx.shape)
    else:
        jj = jnp.clip(idx, 0, n)
        dx, dy = points[:, 0, None] - pad(x_f[:, 0], 0.0)[jj], points[:, 1, None] - pad(x_f[:, 1], 0.0)[jj]
        p_j, rho_j = pad(p_f, 0.0)[jj], pad(rho_f, 0.0)[jj]
        ok = (idx < n) & pad(active_f, False)[jj]
    if faces is not None:
        normal, depth, reach = faces
        ok = ok & (depth[:, None] + dx * normal[:, 0, None] + dy * normal[:, 1, None] < reach[:, None])
    r = safe_hypot(dx, dy)
    w = jnp.where(ok & (r < kernel.support * h), kernel.w(r, h), 0.0)
    value = p_j
    if hydrostatic:
        gx, gy = params.gravity[0], params.gravity[1]
        if acceleration is not None:
            gx, gy = gx - acceleration[:, 0, None], gy - acceleration[:, 1, None]
        value = value + rho_j * (gx * dx + gy * dy)
    sum_w = jnp.sum(w, axis=1)
    num = jnp.sum(w * value, axis=1)
    some = sum_w > 0
    return jnp.where(some, num / jnp.where(some, sum_w, 1.0), 0.0), sum_w
