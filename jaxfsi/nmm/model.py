"""The solid model's static choices (:class:`SolidModel`): the cover functions' order,
the plane idealisation, the kinematics and the mass matrix, each an object (or its name:
``PLANES``, ``KINEMATICS``, ``MASSES``).

The energy density is psi(E) = mu E:E + lambda/2 tr(E)^2 with E the strain of the
kinematics: small strain (linear elasticity) or the Green-Lagrange strain of a
total-Lagrangian St. Venant-Kirchhoff body, whose large rotations stay strain-free.
"""

import dataclasses

import jax.numpy as jnp

from ..errors import NeedsFloat64
from ..named import chosen


class AbstractPlane:
    """How a 2D body stands for a 3D one: its Lame constants (lambda, mu) [Pa]."""

    name: str

    def lame(self, material):
        """(lambda, mu) [Pa] per material (``material`` a :class:`~jaxfsi.nmm.elastic.Material`)."""
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class PlaneStrain(AbstractPlane):
    """No strain out of the plane (a long body: a dam, a tank wall, a gate)."""

    name = "strain"

    def lame(self, material):
        mu = material.E / (2 * (1 + material.nu))
        return material.E * material.nu / ((1 + material.nu) * (1 - 2 * material.nu)), mu


@dataclasses.dataclass(frozen=True)
class PlaneStress(AbstractPlane):
    """No stress out of the plane (a thin plate): the reduced lambda* = 2 lambda mu /
    (lambda + 2 mu) = E nu / (1 - nu^2)."""

    name = "stress"

    def lame(self, material):
        mu = material.E / (2 * (1 + material.nu))
        return material.E * material.nu / (1 - material.nu ** 2), mu


class AbstractKinematics:
    """The strain E of a displacement gradient H = du/dX and the Cauchy stress of the
    second Piola-Kirchhoff stress S; ``linear``: whether the internal force is linear in u
    (then a run builds its stiffness once)."""

    name: str
    linear: bool

    def strain(self, H):
        raise NotImplementedError

    def cauchy(self, S, H):
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class SmallStrain(AbstractKinematics):
    """Linear elasticity: E = (H + H^T) / 2, sigma = S."""

    name = "linear"
    linear = True

    def strain(self, H):
        return 0.5 * (H + jnp.swapaxes(H, 1, 2))

    def cauchy(self, S, H):
        return S


@dataclasses.dataclass(frozen=True)
class StVenantKirchhoff(AbstractKinematics):
    """Total-Lagrangian St. Venant-Kirchhoff: E = (H + H^T + H^T H) / 2 (Green-Lagrange),
    sigma = F S F^T / det F with F = I + H."""

    name = "svk"
    linear = False

    def strain(self, H):
        return 0.5 * (H + jnp.swapaxes(H, 1, 2) + jnp.einsum("nca,ncb->nab", H, H))

    def cauchy(self, S, H):
        F = jnp.eye(2, dtype=H.dtype) + H
        J = jnp.linalg.det(F)
        return jnp.einsum("nab,nbc,ndc->nad", F, S, F) / J[:, None, None]


class AbstractMass:
    """The mass matrix: ``lumped`` (the row sums on the diagonal) or consistent."""

    name: str
    lumped: bool


@dataclasses.dataclass(frozen=True)
class ConsistentMass(AbstractMass):
    """M = int rho N^T N, from the kinetic energy's quadrature."""

    name = "consistent"
    lumped = False


@dataclasses.dataclass(frozen=True)
class LumpedMass(AbstractMass):
    """Row-sum lumped mass m_i = int rho w_i (constant covers only)."""

    name = "lumped"
    lumped = True


PLANES = {"strain": PlaneStrain(), "stress": PlaneStress()}
KINEMATICS = {"linear": SmallStrain(), "svk": StVenantKirchhoff()}
MASSES = {"consistent": ConsistentMass(), "lumped": LumpedMass()}


@dataclasses.dataclass(frozen=True)
class SolidModel:
    """Static choices: ``order`` of the cover functions (0 constant, 1 linear), ``plane``
    (:class:`PlaneStrain`, :class:`PlaneStress` or "strain", "stress"), ``kinematics``
    (:class:`SmallStrain`, :class:`StVenantKirchhoff` or "linear", "svk": for large
    rotations), ``mass`` (:class:`ConsistentMass`, :class:`LumpedMass` or "consistent",
    "lumped": constant covers only), ``damping``: whether a dynamic step has the damping
    force C v (``Material.damping``; False leaves it out of the step, and that leaf's
    gradient is then an exact zero)."""

    order: int = 0
    plane: AbstractPlane | str = PlaneStress()
    kinematics: AbstractKinematics | str = SmallStrain()
    mass: AbstractMass | str = ConsistentMass()
    damping: bool = False

    def __post_init__(self):
        if self.order not in (0, 1):
            raise ValueError(f"order must be 0 or 1, got {self.order!r}")
        for label, base, names in (("plane", AbstractPlane, PLANES), ("mass", AbstractMass, MASSES),
                                   ("kinematics", AbstractKinematics, KINEMATICS)):
            object.__setattr__(self, label, chosen(label, getattr(self, label), base, names))
        if self.mass.lumped and self.order != 0:
            raise ValueError("a lumped mass needs constant cover functions (order 0)")
        if self.order == 1 and jnp.result_type(float) != jnp.float64:
            # Linear covers on a linear partition of unity are linearly dependent (M and K
            # share a 6-dimensional null space besides K's rigid modes, and near-null modes
            # that grow with refinement): CG stagnates and Newmark diverges in float32.
            raise NeedsFloat64("first-order cover functions (order=1) need float64: enable "
                             "jax_enable_x64 (jaxfsi run --x64) or use order=0")

    @property
    def dofs_per_patch(self) -> int:
        return 2 if self.order == 0 else 6

    @property
    def degree(self) -> int:
        """Polynomial degree the element quadrature must integrate exactly (mass)."""
        return 2 if self.order == 0 else 4
