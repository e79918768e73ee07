"""Kernel moments, signs and gradients (after PySPH's kernel tests)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxfsi.options import SPHOptions
from jaxfsi.sph.kernels import H_FACTORS, CubicSpline, ModifiedGaussian, WendlandC2, safe_norm

KERNELS = [WendlandC2(), CubicSpline(), ModifiedGaussian(), ModifiedGaussian(support=2.5)]
IDS = ["wendland_c2", "cubic_spline", "gaussian_3h", "gaussian_2.5h"]


def _lattice_pairs(dx, h, kernel, offset=(0.0, 0.0)):
    n = int(np.ceil(kernel.support * h / dx)) + 2
    g = (np.arange(-n, n + 1)) * dx
    X, Y = np.meshgrid(g, g)
    x_j = np.stack([X.ravel(), Y.ravel()], 1) + np.asarray(offset)
    return jnp.asarray(-x_j)  # x_ij from a point at the origin


# each kernel at the h/dx the scenes use it at (H_FACTORS), and the Gaussian at a wider h
RESOLVED = [(cls(), h_factor) for cls, h_factor in H_FACTORS.items()] + [(ModifiedGaussian(), 1.33)]
OFFSETS = [(a, b) for a in np.linspace(0.0, 0.5, 6) for b in np.linspace(0.0, 0.5, 6)]


@pytest.mark.parametrize(("kernel", "h_factor"), RESOLVED,
                         ids=[f"{type(k).__name__}_{f}" for k, f in RESOLVED])
def test_partition_of_unity_and_moments_in_the_bulk(kernel, h_factor):
    """The lattice sum is 1 within 1e-3 wherever the point lies in the lattice's cell."""
    dx = 0.01
    h = h_factor * dx
    vol = dx * dx
    for offset in OFFSETS:
        r = safe_norm(_lattice_pairs(dx, h, kernel, (offset[0] * dx, offset[1] * dx)))
        assert float(jnp.sum(vol * kernel.w(r, h))) == pytest.approx(1.0, abs=1e-3), offset
    # at a lattice site: the gradient's zeroth moment vanishes by symmetry and its first
    # moment sum V x_ij grad_i W is -identity to the lattice's discretisation error
    x_ij = _lattice_pairs(dx, h, kernel)
    grad = kernel.grad(x_ij, h)
    assert np.allclose(np.asarray(jnp.sum(vol * grad, axis=0)) * h, 0.0, atol=1e-9)
    moment = np.asarray(jnp.einsum("na,nb->ab", vol * x_ij, grad))
    assert np.allclose(moment, -np.eye(2), atol=1.5e-2)


def test_the_scenes_default_h_is_the_kernels():
    for cls, h_factor in H_FACTORS.items():
        assert SPHOptions(kernel=cls()).h_factor == h_factor
    assert SPHOptions().kernel == ModifiedGaussian() and SPHOptions().h_factor == 1.0


def test_wendland_lattice_error_falls_with_h_over_dx():
    kernel, dx = WendlandC2(), 1.0
    errors = []
    for h_factor in (1.3, 2.0, 3.0):
        r = safe_norm(_lattice_pairs(dx, h_factor * dx, kernel))
        errors.append(abs(float(jnp.sum(kernel.w(r, h_factor * dx))) - 1.0))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-3


@pytest.mark.parametrize("kernel", KERNELS, ids=IDS)
def test_gradient_matches_autodiff_and_is_attractive(kernel):
    h = 0.02
    r = jnp.linspace(0.0, 1.05 * kernel.support * h, 301)
    dw_dr = jax.vmap(jax.grad(lambda s: kernel.w(s, h)))(r)
    assert np.allclose(np.asarray(kernel.f(r, h) * r), np.asarray(dw_dr), rtol=1e-6,
                       atol=1e-8 * float(kernel.w(0.0, h)) / h)
    assert np.all(np.asarray(dw_dr) <= 1e-12)  # monotone: the kernel never rises with r
    assert np.all(np.asarray(kernel.w(r, h)) >= 0)
    outside = r >= kernel.support * h
    assert np.all(np.asarray(kernel.w(r, h))[np.asarray(outside)] == 0)


@pytest.mark.parametrize("kernel", KERNELS, ids=IDS)
def test_finite_at_zero_distance_in_value_and_gradient(kernel):
    h = 0.02
    x_ij = jnp.zeros(2)

    def energy(x):
        return kernel.w(safe_norm(x), h) + jnp.sum(kernel.grad(x, h) ** 2)

    value, grad = jax.value_and_grad(energy)(x_ij)
    assert np.isfinite(float(value)) and np.all(np.isfinite(np.asarray(grad)))
    assert np.all(np.asarray(kernel.grad(x_ij, h)) == 0)
    hessian = jax.hessian(lambda x: kernel.w(safe_norm(x), h))(x_ij)
    assert np.all(np.isfinite(np.asarray(hessian)))
