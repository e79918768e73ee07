"""The WCSPH rates (:mod:`jaxfsi.sph.fluid`): the reactions they return are the pair forces
the wall puts on the fluid, for boundary pieces (virtual particles) and volume particles
(dummy) alike."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.params import Params
from jaxfsi.sph import fluid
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
        active=jnp.ones(n, bool), is_fluid=jnp.arange(n) < nf,
        normal=jnp.zeros((n, 2)).at[nf:, 1].set(1.0),
        length=jnp.asarray(np.r_[np.zeros(nf), np.full(30, 0.01 if surface else 0.0)]), depth=jnp.zeros(n),
        reach=jnp.full(n, jnp.inf))
    idx = jnp.asarray(np.tile(np.arange(nf, n), (nf, 1)))  # every wall particle a neighbour
    dv, _, reaction, _ = fluid.rates(kernel, h, params, P, idx, delta_sph=False, surface_walls=surface,
                                  spacing=0.01, reactions=True)
    on_fluid = 0.4 * (dv - jnp.asarray(params.gravity))
    assert float(jnp.abs(on_fluid).max()) > 1.0  # the wall does push
    np.testing.assert_allclose(jnp.sum(reaction, axis=0), -jnp.sum(on_fluid, axis=0), rtol=1e-12)
