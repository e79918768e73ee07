"""What a run records every step: pressure probes, the surge front, the run-up on a wall.

An observer is a static object (its points are tuples, so it is part of the jit key)
called with the fluid at the end of each step; it returns a small array.
"""

import abc

import equinox as eqx
import jax.numpy as jnp

from .fluid import interpolate_pressure


class AbstractObserver(eqx.Module):
    @abc.abstractmethod
    def __call__(self, kernel, h, params, x, v, rho, p, active):
        """A record of the fluid state (x, v, rho, p, active of the fluid rows)."""

    def check(self, lower, upper):
        """Raise ``ValueError`` if the sensor lies outside the domain [lower, upper] [m]."""


def _inside(points, lower, upper, what):
    for point in points:
        if not all(lo <= c <= hi for c, lo, hi in zip(point, lower, upper)):
            raise ValueError(f"{what} {tuple(point)} lies outside the domain {lower}-{upper}")


class PressureProbe(AbstractObserver):
    """Pressure [Pa] at fixed points on a wall (a sensor), by eq. (9) with the
    hydrostatic correction of Adami et al. (2012) from the fluid particles to the point."""

    points: tuple[tuple[float, float], ...] = eqx.field(static=True)

    def __call__(self, kernel, h, params, x, v, rho, p, active):
        points = jnp.asarray(self.points, x.dtype)
        value, _ = interpolate_pressure(kernel, h, params, points, x, p, rho, active, hydrostatic=True)
        return value

    def check(self, lower, upper):
        _inside(self.points, lower, upper, "pressure probe")


class FieldProbe(AbstractObserver):
    """The fluid's velocity [m/s] (``field`` "v", (m, 2)) or density [kg/m^3] ("rho", (m,))
    at fixed points: the Shepard average sum_j f_j W_ij / sum_j W_ij over the active
    particles near each (0 where none is)."""

    points: tuple[tuple[float, float], ...] = eqx.field(static=True)
    field: str = eqx.field(static=True)

    def __call__(self, kernel, h, params, x, v, rho, p, active):
        points = jnp.asarray(self.points, x.dtype)

        def average(f):  # eq. (9)'s Shepard average, of any field
            return interpolate_pressure(kernel, h, params, points, x, f, rho, active, hydrostatic=False)[0]

        if self.field == "v":
            return jnp.stack([average(v[:, 0]), average(v[:, 1])], axis=1)
        return average(rho)

    def check(self, lower, upper):
        _inside(self.points, lower, upper, f"{self.field} probe")


class SurgeFront(AbstractObserver):
    """x [m] of the leading active fluid particle within ``band`` [m] of the floor ``y0``."""

    y0: float = eqx.field(static=True)
    band: float = eqx.field(static=True)

    def __call__(self, kernel, h, params, x, v, rho, p, active):
        near_floor = active & (x[:, 1] < self.y0 + self.band)
        return jnp.max(jnp.where(near_floor, x[:, 0], -jnp.inf))


class RunUp(AbstractObserver):
    """y [m] of the highest active fluid particle within ``band`` [m] of the wall x = ``x0``
    (the run-up, or impact height, on a vertical wall)."""

    x0: float = eqx.field(static=True)
    band: float = eqx.field(static=True)

    def __call__(self, kernel, h, params, x, v, rho, p, active):
        near_wall = active & (jnp.abs(x[:, 0] - self.x0) < self.band)
        return jnp.max(jnp.where(near_wall, x[:, 1], -jnp.inf))


class KineticEnergy(AbstractObserver):
    """Kinetic energy per unit thickness [J/m] and r.m.s. speed [m/s] of the active fluid,
    with particle volumes taken as mass / rho0 = dx^2 (``volume``)."""

    volume: float = eqx.field(static=True)

    def __call__(self, kernel, h, params, x, v, rho, p, active):
        v2 = jnp.where(active, jnp.sum(v * v, axis=1), 0.0)
        n = jnp.maximum(jnp.sum(active), 1)
        energy = 0.5 * params.rho0 * self.volume * jnp.sum(v2)
        return jnp.stack([energy, jnp.sqrt(jnp.sum(v2) / n)])
