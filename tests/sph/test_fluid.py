"""The WCSPH rates (:mod:`jaxfsi.sph.fluid`): the reactions they return are the pair forces
the wall puts on the fluid, for boundary pieces (virtual particles) and volume particles
(dummy) alike; the half list's rates are the sums over every pair; the laminar viscosity
left out changes nothing where nu is 0."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.params import Params
from jaxfsi.sph import fluid, neighbors
from jaxfsi.sph.kernels import ModifiedGaussian


@pytest.mark.parametrize("surface", [True, False])
def test_reactions_are_the_pair_forces_the_wall_puts_on_the_fluid(surface):
    # Fluid particles more than a kernel support apart feel only the wall: m_i (dv_i - g)
    # is then the wall's force on each, and the reactions must sum to minus it; for
    # boundary pieces (virtual particles) and volume particles (dummy) alike.
    kernel, h = ModifiedGaussian(), 0.02
    params = Params(rho0=1000.0, c0=20.0, alpha=0.05, gravity=(0.0, -9.8))
    x_f = np.array([[0.05, 0.012], [0.15, 0.018], [0.25, 0.009]])
    x_w = np.stack([np.arange(0.005, 0.3, 0.01), np.zeros(30)], axis=1)
    n, nf = len(x_f) + len(x_w), len(x_f)
    x = jnp.asarray(np.concatenate([x_f, x_w]))
    rho = jnp.asarray(np.r_[1000.5, 1001.0, 999.8, np.full(30, 1000.2)])
    P = fluid.Particles(
        x=x, v=jnp.zeros((n, 2)).at[:nf, 1].set(-0.1), rho=rho,
        p=jnp.asarray(np.r_[100.0, 200.0, 50.0, np.linspace(150.0, 250.0, 30)]),
        m=jnp.asarray(np.r_[np.full(nf, 0.4), np.full(30, 0.0 if surface else 0.1)]),
        active=jnp.ones(n, bool),
        normal=jnp.zeros((n, 2)).at[nf:, 1].set(1.0),
        length=jnp.asarray(np.r_[np.zeros(nf), np.full(30, 0.01 if surface else 0.0)]), depth=jnp.zeros(n),
        reach=jnp.full(n, jnp.inf))
    idx = jnp.full((nf, 1), n)  # no fluid neighbours
    idx_wall = jnp.asarray(np.tile(np.arange(nf), (30, 1)))  # every fluid particle near every wall particle
    dv, _, reaction, _ = fluid.rates(kernel, h, params, P, idx, idx_wall, delta_sph=False,
                                     surface_walls=surface, spacing=0.01, reactions=True)
    on_fluid = 0.4 * (dv - jnp.asarray(params.gravity))
    assert float(jnp.abs(on_fluid).max()) > 1.0  # the wall does push
    np.testing.assert_allclose(jnp.sum(reaction, axis=0), -jnp.sum(on_fluid, axis=0), rtol=1e-12)


def _all_pairs(kernel, h, params, x, v, rho, p, m):
    """Eqs. (5)-(6) with Monaghan's and Morris's viscosities and delta-SPH, summed over every
    ordered pair within the support (numpy, the equations as written)."""
    d = x[:, None] - x[None]  # x_ij
    r = np.linalg.norm(d, axis=2)
    near = (r < kernel.support * h) & ~np.eye(len(x), dtype=bool)
    f = np.where(near, np.asarray(kernel.f(jnp.asarray(r), h)), 0.0)
    grad = f[..., None] * d
    vij = v[:, None] - v[None]
    eta2 = 0.01 * h**2
    rho_i, rho_j, vol_j = rho[:, None], rho[None], (m / rho)[None]
    drho = rho * np.sum(vol_j * np.sum(vij * grad, axis=2), axis=1)
    v_dot_x = np.sum(vij * d, axis=2)
    mu = h * v_dot_x / (r**2 + eta2)
    pi_ij = np.where(v_dot_x < 0, -params.alpha * params.c0 * mu / (0.5 * (rho_i + rho_j)), 0.0)
    scalar = m[None] * ((p[:, None] + p[None]) / (rho_i * rho_j) + pi_ij)
    laminar = m[None] * 4.0 * params.nu * f * r**2 / ((rho_i + rho_j) * (r**2 + eta2))
    dv = np.sum(-scalar[..., None] * grad + laminar[..., None] * vij, axis=1) + np.asarray(params.gravity)
    hydro = -params.rho0 * np.sum(np.asarray(params.gravity) * d, axis=2) / params.c0**2
    psi = 2.0 * (rho_j - rho_i - hydro) * (-f * r**2) / (r**2 + eta2)
    drho = drho + np.sum(params.delta * h * params.c0 * vol_j * psi, axis=1)
    return dv, drho


def test_rates_from_the_half_list_are_the_sums_over_every_pair():
    # Each fluid pair is listed once (neighbors.build); the rates add its share to both ends,
    # and must be the sums over every ordered pair, as eqs. (5)-(6) are written.
    rng = np.random.default_rng(5)
    dx = 0.01
    g = np.arange(12) * dx
    x = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2) + 0.2 * dx * rng.standard_normal((144, 2))
    n = len(x)
    v, rho = 0.3 * rng.standard_normal((n, 2)), 1000.0 + 5.0 * rng.standard_normal(n)
    params = Params(rho0=1000.0, c0=20.0, alpha=0.1, nu=1e-3, gravity=(0.0, -9.8))
    p = 20.0**2 * (rho - 1000.0)
    m = np.full(n, 1000.0 * dx * dx) * (1.0 + 0.1 * rng.random(n))
    kernel, h = ModifiedGaussian(), dx
    ones = np.ones(n, bool)
    spec = neighbors.allocate(x, ones, n, r_cut=kernel.support * h, lower=(-0.1, -0.1), upper=(0.3, 0.3))
    idx = neighbors.build(spec, jnp.asarray(x), jnp.asarray(ones), n).idx
    assert idx.shape[1] < 0.75 * spec.cell_capacity * 9  # a half list: far fewer slots than candidates
    P = fluid.Particles(x=jnp.asarray(x), v=jnp.asarray(v), rho=jnp.asarray(rho), p=jnp.asarray(p),
                        m=jnp.asarray(m), active=jnp.asarray(ones), normal=jnp.zeros((n, 2)),
                        length=jnp.zeros(n), depth=jnp.zeros(n), reach=jnp.full(n, jnp.inf))
    out = fluid.rates(kernel, h, params, P, idx, delta_sph=True, surface_walls=False, spacing=None)
    dv, drho = _all_pairs(kernel, h, params, x, v, rho, p, m)
    np.testing.assert_allclose(out.dv, dv, rtol=1e-10, atol=1e-10 * np.abs(dv).max())
    np.testing.assert_allclose(out.drho, drho, rtol=1e-10, atol=1e-10 * np.abs(drho).max())


def test_the_laminar_viscosity_left_out_changes_nothing_where_nu_is_zero():
    # A scene made with nu = 0 leaves Morris's term out of its step (SPHOptions): its rates
    # must be those of the step with the term traced at nu = 0 (to round-off: the compiler
    # may fuse the sums differently), fluid and wall pairs alike; at nu > 0 the term is there.
    rng = np.random.default_rng(2)
    dx, nf = 0.01, 64
    g = np.arange(8) * dx
    x_f = np.stack(np.meshgrid(g, g + 2 * dx), -1).reshape(-1, 2) + 0.1 * dx * rng.standard_normal((nf, 2))
    x_w = np.stack([np.arange(-0.02, 0.1, dx), np.zeros(12)], axis=1)
    x = np.concatenate([x_f, x_w])
    n = len(x)
    v = jnp.asarray(0.3 * rng.standard_normal((n, 2))).at[nf:].set(0.0)
    P = fluid.Particles(x=jnp.asarray(x), v=v, rho=jnp.asarray(1000.0 + rng.standard_normal(n)),
                        p=jnp.asarray(rng.random(n) * 100.0), m=jnp.full(n, 0.1), active=jnp.ones(n, bool),
                        normal=jnp.zeros((n, 2)).at[nf:, 1].set(1.0), length=jnp.zeros(n), depth=jnp.zeros(n),
                        reach=jnp.full(n, jnp.inf))
    ones = np.ones(n, bool)
    kernel, h = ModifiedGaussian(), dx
    spec = neighbors.allocate(x, ones, nf, r_cut=kernel.support * h, lower=(-0.1, -0.1), upper=(0.2, 0.2))
    idx = neighbors.build(spec, jnp.asarray(x), jnp.asarray(ones), nf).idx

    @functools.partial(jax.jit, static_argnums=1)  # one compile a flag, not one an operation
    def rates(nu, laminar):
        params = Params(rho0=1000.0, c0=20.0, alpha=0.1, nu=nu, gravity=(0.0, -9.8))
        out = fluid.rates(kernel, h, params, P, idx[:nf], idx[nf:], delta_sph=True, surface_walls=False,
                          spacing=dx, laminar_viscosity=laminar)
        return out.dv, out.drho

    for with_term, without in zip(rates(0.0, True), rates(0.0, False)):  # compiled: to round-off
        scale = float(jnp.abs(with_term).max())
        np.testing.assert_allclose(without, with_term, rtol=1e-13, atol=1e-13 * scale)
    assert not np.allclose(rates(1e-2, True)[0], rates(1e-2, False)[0], rtol=1e-6, atol=0.0)
