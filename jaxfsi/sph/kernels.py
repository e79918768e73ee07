"""SPH smoothing kernels in 2D: the paper's modified Gaussian, Wendland C2, cubic spline.

Each kernel gives the value ``W(r, h)`` [1/m^2] and the radial factor
``F(r, h) = (dW/dr) / r`` [1/m^4], so that the gradient with respect to the first
particle is ``grad_i W_ij = F(r_ij) * x_ij`` with ``x_ij = x_i - x_j``. ``F`` is
finite at r = 0 for all three kernels, so no ``1/r`` ever appears and the pair
geometry is NaN-free in value and in gradient (see :func:`safe_norm`).
"""

import abc
import math

import equinox as eqx
import jax.numpy as jnp


def safe_hypot(dx, dy):
    """|(dx, dy)| [m], elementwise, with a finite gradient at (0, 0) (double where)."""
    r2 = dx * dx + dy * dy
    positive = r2 > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, r2, 1.0)), 0.0)


def safe_norm(x_ij):
    """|x_ij| of 2D vectors along the last axis (:func:`safe_hypot`)."""
    return safe_hypot(x_ij[..., 0], x_ij[..., 1])


class AbstractKernel(eqx.Module):
    """A radial kernel with compact support ``support * h`` (``support`` set by each kernel)."""

    @abc.abstractmethod
    def w(self, r, h):
        """Kernel value W(r, h) [1/m^2]."""

    @abc.abstractmethod
    def f(self, r, h):
        """Radial factor (dW/dr)/r [1/m^4]; grad_i W_ij = f * x_ij."""

    def grad(self, x_ij, h):
        """grad_i W(|x_ij|, h) for pair vectors ``x_ij`` of shape (..., 2) [1/m^3]."""
        return self.f(safe_norm(x_ij), h)[..., None] * x_ij


class WendlandC2(AbstractKernel):
    """Wendland C2 (Wendland 1995), 2D: W = 7/(4 pi h^2) (1 - q/2)^4 (2q + 1), q <= 2."""

    support = 2.0

    def w(self, r, h):
        q = r / h
        t = jnp.clip(1.0 - 0.5 * q, 0.0, None)
        return 7.0 / (4.0 * math.pi * h**2) * t**4 * (2.0 * q + 1.0)

    def f(self, r, h):
        q = r / h
        t = jnp.clip(1.0 - 0.5 * q, 0.0, None)
        return -5.0 * 7.0 / (4.0 * math.pi * h**4) * t**3


class CubicSpline(AbstractKernel):
    """Monaghan & Lattanzio (1985) cubic B-spline, 2D normalisation 10/(7 pi h^2), q <= 2."""

    support = 2.0

    def w(self, r, h):
        q = r / h
        s = 10.0 / (7.0 * math.pi * h**2)
        inner = 1.0 - 1.5 * q**2 + 0.75 * q**3
        outer = 0.25 * jnp.clip(2.0 - q, 0.0, None) ** 3
        return s * jnp.where(q < 1.0, inner, outer)

    def f(self, r, h):
        q = r / h
        s = 10.0 / (7.0 * math.pi * h**4)
        inner = -3.0 + 2.25 * q
        outer = -0.75 * jnp.clip(2.0 - q, 0.0, None) ** 2 / jnp.where(q < 1.0, 1.0, q)
        return s * jnp.where(q < 1.0, inner, outer)


class ModifiedGaussian(AbstractKernel):
    """The paper's kernel, eq. (2) (after Cherfils et al. 2012), 2D.

    ``W = (exp(-(r/kh)^2) - exp(-(dc/kh)^2)) / (2 pi int_0^dc S (...) dS)`` for
    r < dc, with the cut-off ``dc = support * h``. With a = kh and E = exp(-dc^2/a^2)
    the denominator is ``pi (a^2 (1 - E) - dc^2 E)``.
    """

    support: float = 3.0
    k: float = 1.0

    def __check_init__(self):
        if not (self.support > 0 and self.k > 0):
            raise ValueError("ModifiedGaussian needs support > 0 and k > 0")

    def _norm(self, h):
        a2 = (self.k * h) ** 2
        dc2 = (self.support * h) ** 2
        e = math.exp(-self.support**2 / self.k**2)
        return math.pi * (a2 * (1.0 - e) - dc2 * e), a2, e

    def w(self, r, h):
        norm, a2, e = self._norm(h)
        return jnp.where(r < self.support * h, (jnp.exp(-(r**2) / a2) - e) / norm, 0.0)

    def f(self, r, h):
        norm, a2, _ = self._norm(h)
        return jnp.where(r < self.support * h, -2.0 / a2 * jnp.exp(-(r**2) / a2) / norm, 0.0)


#: kernel class -> the h/dx a scene uses it at: the smallest (to 0.05) at which its lattice sum
#: sum_j dx^2 W(x - x_j) is 1 +- 1e-3 wherever x lies in the lattice's cell and the gradient's
#: first moment sum_j dx^2 x_ij grad W_ij is -I within 1.5e-2 (at 1.3 dx, PySPH's choice for
#: both splines, Wendland C2's sum is 1 + 1.05e-2 and the cubic's 1 + 1.07e-3)
H_FACTORS = {ModifiedGaussian: 1.0, WendlandC2: 2.2, CubicSpline: 1.8}

#: the kernels by the names a user types (CLI, scene keywords, :func:`jaxfsi.make_scene`)
KERNELS = {"gaussian": ModifiedGaussian(), "wendland": WendlandC2(), "cubic": CubicSpline()}
