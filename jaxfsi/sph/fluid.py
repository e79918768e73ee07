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
    boundary pieces); active (n,) bool; normal (n, 2) of wall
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
    normal: jax.Array
    length: jax.Array
    depth: jax.Array
    reach: jax.Array


def pad(a, value):
    """Append one padding row (the target of padded neighbour indices)."""
    fill = jnp.full((1,) + a.shape[1:], value, a.dtype)
    return jnp.concatenate([a, fill])


def _gather(idx, a, fill=0.0):
    """``a`` (n,) at the neighbour indices ``idx``, the padding index n giving ``fill``."""
    return pad(a, fill)[idx]


def _own(a):
    """A row's own value beside its (rows, K) pair arrays."""
    return a[:, None]


def _offsets(P, idx):
    """x_ij = x_i - x_j [m], by components, of the fluid rows i to their listed neighbours
    j = ``idx`` (nf, K)."""
    nf = idx.shape[0]
    return _own(P.x[:nf, 0]) - _gather(idx, P.x[:, 0]), _own(P.x[:nf, 1]) - _gather(idx, P.x[:, 1])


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


def deepest_crossing(behind, along2, face, spacing, idx_wall, n_fluid):
    """``(s (nf,) [m], row (nf,))`` from the pairs of the wall rows with their fluid
    neighbours ``idx_wall`` (n_wall, K): each fluid particle's deepest crossing of a face
    within a spacing along it (-inf: no face) and the wall row of that face (the lowest
    such row; n_wall where s <= 0)."""
    n_wall = idx_wall.shape[0]
    crossed = jnp.where(face & (along2 < spacing**2), behind, -jnp.inf)
    target = jnp.minimum(idx_wall, n_fluid)  # the padding index: a dropped row
    s = jnp.full(n_fluid + 1, -jnp.inf, crossed.dtype).at[target].max(crossed)
    rows = jnp.broadcast_to(jnp.arange(n_wall, dtype=jnp.int32)[:, None], idx_wall.shape)
    deepest = jnp.full(n_fluid + 1, n_wall, jnp.int32).at[target].min(
        jnp.where(crossed == s[target], rows, n_wall))
    s = s[:n_fluid]
    return s, jnp.where(s > 0, deepest[:n_fluid], n_wall)


class Rates(NamedTuple):
    """dv_dt (nf, 2) [m/s^2], drho_dt (nf,) [kg/m^3/s]; reaction (n_wall, 2) [N/m] or None;
    crossing: ``(s, row)`` of :func:`deepest_crossing` at these positions, or None."""

    dv: jax.Array
    drho: jax.Array
    reaction: jax.Array | None = None
    crossing: tuple[jax.Array, jax.Array] | None = None


def _pair_geometry(kernel, h, dx, dy, listed):
    """``(r, valid, f, r2)`` of pair offsets (dx, dy) [m]: distance, the ``listed`` pairs
    within the kernel's support, its radial factor there (0 elsewhere) and r^2."""
    r = safe_hypot(dx, dy)
    valid = listed & (r < kernel.support * h)
    return r, valid, jnp.where(valid, kernel.f(r, h), 0.0), r * r


def _momentum(params, h, f, dx, dy, r2, vx, vy, m_j, rho_i, rho_j, p_i, p_j, artificial_viscosity,
              laminar_viscosity):
    """Eq. (6)'s pair terms for particle i, ``(ax, ay)`` [m/s^2]: pressure and Monaghan's
    artificial viscosity ``-m_j ((p_i + p_j)/(rho_i rho_j) + Pi_ij) grad_i W_ij`` and the
    laminar viscosity of Morris et al. (1997), for offsets x_ij = (dx, dy), v_ij = (vx, vy);
    either viscosity left out (not traced) where its flag is off."""
    eta2 = 0.01 * h**2
    gx, gy = f * dx, f * dy  # grad_i W_ij
    scalar = (p_i + p_j) / (rho_i * rho_j)
    if artificial_viscosity:
        with jax.named_scope("artificial_viscosity"):
            v_dot_x = vx * dx + vy * dy
            mu = h * v_dot_x / (r2 + eta2)
            viscous = -params.alpha * params.c0 * mu / (0.5 * (rho_i + rho_j))
            scalar = scalar + jnp.where(v_dot_x < 0, viscous, 0.0)
    ax, ay = -scalar * gx, -scalar * gy
    if laminar_viscosity:
        # Morris: x_ij . grad W = f r^2 <= 0, so the laminar term damps the relative velocity.
        laminar = 4.0 * params.nu * f * r2 / ((rho_i + rho_j) * (r2 + eta2))
        ax, ay = ax + laminar * vx, ay + laminar * vy
    return m_j * ax, m_j * ay


def rates(kernel: AbstractKernel, h, params, particles: Particles, idx, idx_wall=None, *, delta_sph: bool,
          surface_walls: bool, spacing: float | None, reactions: bool = False,
          artificial_viscosity: bool = True, laminar_viscosity: bool = True) -> Rates:
    """Time derivatives of the ``nf = idx.shape[0]`` fluid rows, a :class:`Rates`, from
    each fluid row's fluid neighbours ``idx`` (nf, K) and each wall row's fluid
    neighbours ``idx_wall`` (n_wall, K_w) (the fluid-wall pairs are evaluated from the
    wall rows; None: no wall rows):

    - continuity, eq. (5): ``drho_i/dt = rho_i sum_j (m_j / rho_j) v_ij . grad_i W_ij``;
    - momentum, eq. (6) with sigma = -p I: ``-sum_j m_j (p_i + p_j)/(rho_i rho_j) grad_i W_ij``,
      plus Monaghan's artificial viscosity ``Pi_ij = -alpha c0 mu_ij / rho_ij`` (approaching
      pairs only; not traced without ``artificial_viscosity``), the laminar viscosity of
      Morris et al. (1997) (not traced without ``laminar_viscosity``) and gravity;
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
    nf, P = idx.shape[0], particles
    sums = _fluid_pairs(kernel, h, params, P, idx, delta_sph=delta_sph, surface_walls=surface_walls,
                        artificial_viscosity=artificial_viscosity, laminar_viscosity=laminar_viscosity)
    gamma = None
    if surface_walls:
        w0 = kernel.w(jnp.zeros((), P.x.dtype), h)
        gamma = P.m[:nf] / P.rho[:nf] * w0 + sums["completeness"]
    reaction = crossing = None
    if idx_wall is not None:
        on_fluid, reaction, crossing = _wall_pairs(
            kernel, h, params, P, nf, idx_wall, gamma, spacing=spacing, surface_walls=surface_walls,
            reactions=reactions, artificial_viscosity=artificial_viscosity,
            laminar_viscosity=laminar_viscosity)
        for k, name in enumerate(("continuity", "ax", "ay")):
            sums[name] = sums[name] + on_fluid[:, k]
    drho, dv = sums["continuity"], jnp.stack([sums["ax"], sums["ay"]], axis=1)
    if delta_sph:
        drho = drho + sums["diffusion"]
    if surface_walls:
        dv, drho = dv / gamma[:, None], drho / gamma
    return Rates(dv + params.gravity, drho, reaction, crossing)


def _both_ends(idx, shares):
    """Per-row sums of pair terms over the half list ``idx`` (nf, K): ``shares`` maps a
    name to ``(own, other)`` (nf, K), each pair's term for its row (summed along the row)
    and for the listed neighbour (added to that neighbour's row). The neighbours' terms
    are scattered in one pass, made apart first (fused into the scatter they are not
    vectorised)."""
    nf = idx.shape[0]
    names = list(shares)
    others = jax.lax.optimization_barrier([shares[k][1] for k in names])
    scattered = jnp.zeros((nf + 1, len(names)), others[0].dtype).at[jnp.minimum(idx, nf)].add(
        jnp.stack(others, axis=-1))
    return {k: jnp.sum(shares[k][0], axis=1) + scattered[:nf, c] for c, k in enumerate(names)}


def _fluid_pairs(kernel, h, params, P: Particles, idx, *, delta_sph, surface_walls, artificial_viscosity,
                 laminar_viscosity):
    """The fluid-fluid sums of :func:`rates` over the pairs listed once each in ``idx``
    (nf, K) (the half list of :func:`jaxfsi.sph.neighbors.build`), each pair's share for
    both ends: ``{continuity, ax, ay[, diffusion][, completeness]}``, each (nf,). The
    shares follow from the pair's symmetry: v_ji . grad_j W_ji = v_ij . grad_i W_ij,
    the momentum and diffusion terms change sign (and m_j, V_j become m_i, V_i)."""
    nf = idx.shape[0]
    dx, dy = _offsets(P, idx)
    r, valid, f, r2 = _pair_geometry(kernel, h, dx, dy, _gather(idx, P.active, False))
    rho_i, rho_j, m_j = _own(P.rho[:nf]), _gather(idx, P.rho, 1.0), _gather(idx, P.m)
    m_i = _own(P.m[:nf])
    vol_i, vol_j = m_i / rho_i, m_j / rho_j
    vx = _own(P.v[:nf, 0]) - _gather(idx, P.v[:, 0])  # v_ij
    vy = _own(P.v[:nf, 1]) - _gather(idx, P.v[:, 1])
    tx, ty = _momentum(params, h, f, dx, dy, r2, vx, vy, 1.0, rho_i, rho_j, _own(P.p[:nf]), _gather(idx, P.p),
                       artificial_viscosity, laminar_viscosity)  # per unit mass of the other end
    c = f * (vx * dx + vy * dy)  # v_ij . grad_i W_ij
    shares = {"continuity": (vol_j * c, vol_i * c), "ax": (m_j * tx, -m_i * tx), "ay": (m_j * ty, -m_i * ty)}
    if delta_sph:
        with jax.named_scope("delta_sph"):
            eta2 = 0.01 * h**2
            hydro = -params.rho0 * (params.gravity[0] * dx + params.gravity[1] * dy) / params.c0**2
            psi = params.delta * h * params.c0 * 2.0 * (rho_j - rho_i - hydro) * (-f * r2) / (r2 + eta2)
            shares["diffusion"] = (vol_j * psi, -vol_i * psi)
    if surface_walls:
        w = jnp.where(valid, kernel.w(r, h), 0.0)
        shares["completeness"] = (vol_j * w, vol_i * w)
    sums = _both_ends(idx, shares)
    sums["continuity"] = P.rho[:nf] * sums["continuity"]  # eq. (5)
    return sums


def _wall_pairs(kernel, h, params, P: Particles, nf, idx_wall, gamma, *, spacing, surface_walls, reactions,
                artificial_viscosity, laminar_viscosity):
    """The fluid-wall pairs of :func:`rates`, evaluated from the wall rows w (from row nf of
    ``P``) and their fluid neighbours i = ``idx_wall`` (n_wall, K): ``(on_fluid (nf, 3),
    reaction, crossing)``, what the walls add to each fluid particle's continuity, ax and
    ay, the reaction on each wall row (None without ``reactions``) and the crossings
    (None without ``spacing``).

    Volume particles (dummy) enter eqs. (5)-(6) as neighbours of mass m_w; boundary
    pieces (``surface_walls``, m_w = 0) through the boundary integrals
    ``(p_w + p_i)/rho_i W_iw n_w l_w`` and ``-rho_i W_iw (v_i - v_w) . n_w l_w``.
    """
    W = jax.tree.map(lambda a: a[nf:], P)
    dx = _gather(idx_wall, P.x[:, 0]) - _own(W.x[:, 0])  # x_iw = x_i - x_w
    dy = _gather(idx_wall, P.x[:, 1]) - _own(W.x[:, 1])
    nx, ny, depth = _own(W.normal[:, 0]), _own(W.normal[:, 1]), _own(W.depth)
    behind = depth - (dx * nx + dy * ny)
    valid = _gather(idx_wall, P.active, False) & _own(W.active) & (behind < _own(W.reach))
    r, valid, f, r2 = _pair_geometry(kernel, h, dx, dy, valid)
    rho_i, p_i = _gather(idx_wall, P.rho, 1.0), _gather(idx_wall, P.p)
    vx = _gather(idx_wall, P.v[:, 0]) - _own(W.v[:, 0])  # v_iw
    vy = _gather(idx_wall, P.v[:, 1]) - _own(W.v[:, 1])
    zero = jnp.zeros_like(dx)
    if surface_walls:
        wl = jnp.where(valid, kernel.w(r, h), 0.0) * _own(W.length)
        push = (_own(W.p) + p_i) / rho_i * wl  # along the normal
        continuity, ax, ay = -rho_i * wl * (vx * nx + vy * ny), push * nx, push * ny
    else:
        rho_w, m_w = _own(W.rho), _own(W.m)
        continuity = rho_i * m_w / rho_w * f * (vx * dx + vy * dy)
        ax, ay = _momentum(params, h, f, dx, dy, r2, vx, vy, m_w, rho_i, rho_w, p_i, _own(W.p),
                           artificial_viscosity, laminar_viscosity)
        push = zero
    crossing, backstop = None, zero
    if spacing is not None:
        _, along2, face = wall_faces(dx, dy, nx, ny, depth, valid, spacing)
        crossing = deepest_crossing(behind, along2, face, spacing, idx_wall, nf)
        hat = jnp.maximum(1.0 - along2 / spacing**2, 0.0)
        backstop = 2.0 * params.c0**2 / spacing**2 * jnp.where(face, jnp.maximum(behind, 0.0), 0.0) * hat
        ax, ay = ax + backstop * nx, ay + backstop * ny
    target = jnp.minimum(idx_wall, nf)  # the padding index: a dropped row
    on_fluid = jnp.stack([jnp.zeros(nf + 1, dx.dtype).at[target].add(t)[:nf] for t in (continuity, ax, ay)],
                         axis=1)
    reaction = None
    if reactions:
        # The wall's share of m_i dv_i, with the opposite sign: m_i (push + backstop) / gamma_i
        # for boundary pieces (dv is renormalised by gamma), m_i (ax, ay) for volume particles.
        if surface_walls:
            scale = _gather(idx_wall, P.m[:nf] / gamma) * (push + backstop)
            ox, oy = scale * nx, scale * ny
        else:
            m_i = _gather(idx_wall, P.m)
            ox, oy = m_i * ax, m_i * ay
        reaction = -jnp.stack([jnp.sum(jnp.where(valid, ox, 0.0), axis=1),
                               jnp.sum(jnp.where(valid, oy, 0.0), axis=1)], axis=1)
    return on_fluid, reaction, crossing


def shepard_density(kernel: AbstractKernel, h, particles: Particles, idx):
    """Particle-regularised density of the fluid rows (Liu, Xie & Liu 2005, zeroth order)
    from their fluid pairs, each listed once in ``idx`` (nf, K) (a half list).

    ``rho_i = sum_j m_j W_ij / sum_j (m_j / rho_j) W_ij`` over fluid neighbours and i
    itself; the normalisation keeps free-surface particles at their own density level.
    """
    nf = idx.shape[0]
    P = particles
    r, valid, _, _ = _pair_geometry(kernel, h, *_offsets(P, idx), _gather(idx, P.active, False))
    w = jnp.where(valid, kernel.w(r, h), 0.0)
    m_i, m_j = _own(P.m[:nf]), _gather(idx, P.m)
    vol_i, vol_j = m_i / _own(P.rho[:nf]), m_j / _gather(idx, P.rho, 1.0)
    w0 = kernel.w(jnp.zeros((), r.dtype), h)
    sums = _both_ends(idx, {"mass": (m_j * w, m_i * w), "volume": (vol_j * w, vol_i * w)})
    return (P.m[:nf] * w0 + sums["mass"]) / (P.m[:nf] / P.rho[:nf] * w0 + sums["volume"])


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
