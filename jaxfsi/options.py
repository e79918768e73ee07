"""The options of :func:`jaxfsi.make_scene`, in three groups: the SPH step's
(:class:`SPHOptions`), the neighbour search's (:class:`SearchOptions`) and a coupled
solid's interface (:class:`InterfaceOptions`). Each choice is an object or its name
("wendland", "dummy", "symplectic", "reaction", ...), checked when the group is made,
before any compute."""

import dataclasses
import math

from .coupling.virtual import LOAD_MODELS, AbstractLoadModel, ReactionLoads
from .named import chosen, positive
from .sph.integrators import INTEGRATORS, AbstractIntegrator, Leapfrog
from .sph.kernels import H_FACTORS, KERNELS, AbstractKernel, ModifiedGaussian
from .sph.walls import WALL_MODELS, AbstractWallModel, DummyParticles


@dataclasses.dataclass(frozen=True)
class SPHOptions:
    """The fluid step's static choices, by default those of the shipped scenes: ``kernel``
    (:data:`~jaxfsi.sph.kernels.KERNELS`; the paper's Gaussian, eq. 2) at smoothing length
    h = ``h_factor`` dx (None: the kernel's, :data:`~jaxfsi.sph.kernels.H_FACTORS`, where its
    lattice sum is 1 within 1e-3); ``wall_model`` the rigid walls' boundary particles
    (:data:`~jaxfsi.sph.walls.WALL_MODELS`; "dummy" layers, or eq. 9: "virtual"); ``integrator``
    (:data:`~jaxfsi.sph.integrators.INTEGRATORS`); density regularisation (Shepard) every
    ``shepard_every`` steps (0: never); ``delta_sph``: delta-SPH density diffusion
    (coefficient ``params.delta``); ``artificial_viscosity``: Monaghan's (coefficient
    ``params.alpha``; False leaves it out of the step and of the time-step bound);
    ``laminar_viscosity``: Morris's (coefficient ``params.nu``; None: in the step where the
    scene's nu is not 0, as PySPH does, so a run of an inviscid scene does not evaluate it;
    differentiating with respect to nu from nu = 0 needs True);
    ``max_excluded_fraction``: the run stops (``SimulationError``, naming the step and the
    causes) once it has excluded more than this fraction of its fluid particles (left the
    domain, density out of bounds, moved too far in a step): a flow that blew up."""

    kernel: AbstractKernel | str = ModifiedGaussian()
    h_factor: float | None = None
    wall_model: AbstractWallModel | str = DummyParticles()
    integrator: AbstractIntegrator | str = Leapfrog()
    shepard_every: int = 30
    delta_sph: bool = True
    artificial_viscosity: bool = True
    laminar_viscosity: bool | None = None
    max_excluded_fraction: float = 0.1

    def __post_init__(self):
        for label, base, names in (("kernel", AbstractKernel, KERNELS),
                                   ("integrator", AbstractIntegrator, INTEGRATORS),
                                   ("wall_model", AbstractWallModel, WALL_MODELS)):
            object.__setattr__(self, label, chosen(label, getattr(self, label), base, names))
        if self.h_factor is None:
            if type(self.kernel) not in H_FACTORS:
                raise ValueError(f"h_factor must be given for the kernel {type(self.kernel).__name__}")
            object.__setattr__(self, "h_factor", H_FACTORS[type(self.kernel)])
        positive("h_factor", self.h_factor)
        if not isinstance(self.shepard_every, int) or self.shepard_every < 0:
            raise ValueError(f"shepard_every must be a non-negative integer, got {self.shepard_every!r}")
        if not 0 < self.max_excluded_fraction <= 1:
            raise ValueError(f"max_excluded_fraction must be in (0, 1], got {self.max_excluded_fraction}")


@dataclasses.dataclass(frozen=True)
class SearchOptions:
    """The neighbour search's: the Verlet-list ``skin`` [m] (None: a quarter of the
    kernel support; 0 rebuilds the list every step); ``cell_capacity`` and
    ``max_neighbors``, the particles a cell and a neighbour row hold, ``wet_capacity``
    the wall rows with fluid near them that the pair passes evaluate (None: measured on
    the initial state, with a margin: :func:`jaxfsi.sph.neighbors.allocate`)."""

    skin: float | None = None
    cell_capacity: int | None = None
    max_neighbors: int | None = None
    wet_capacity: int | None = None

    def __post_init__(self):
        if self.skin is not None and not (math.isfinite(self.skin) and self.skin >= 0):
            raise ValueError(f"skin must be a non-negative number of metres, got {self.skin!r}")
        for name in ("cell_capacity", "max_neighbors", "wet_capacity"):
            value = getattr(self, name)
            if value is not None and not (float(value).is_integer() and value > 0):
                raise ValueError(f"{name} must be a positive integer, got {value!r}")


@dataclasses.dataclass(frozen=True)
class InterfaceOptions:
    """A coupled solid's interface: ``load_model``, how the fluid loads the solid ("reaction",
    the shipped scenes' default: :mod:`jaxfsi.coupling`; or "pressure": eq. 10);
    ``load_relaxation`` w in (0, 1]: the solid's load is w times the fluid's new one plus (1
    - w) times its last (1: none), which damps the period-2 mode of the staggered step (a
    light solid against a stiff fluid; the impulse the solid lags behind the fluid stays (1
    - w)/w steps' change of the load); ``impedance``: the solid's step takes the part of the
    fluid's load that answers its normal velocity, rho0 c0 v_n, implicitly
    (:func:`jaxfsi.coupling.impedance`): a solid lighter than the fluid a sound wave crosses
    in a step (areal mass rho_s t below rho0 c0 dt) needs it, or its wet modes near omega dt
    ~ 1 grow; it adds rho0 c0 dt of mass per unit boundary length to the slow modes (an
    O(dt) error); ``crack_faces``: a cracking solid's crack faces get virtual particles
    where they open wider than dx, so the fluid can enter the crack and push on its faces
    (:func:`jaxfsi.coupling.with_crack_faces`; False: the fluid stays out)."""

    load_model: AbstractLoadModel | str = ReactionLoads()
    load_relaxation: float = 1.0
    impedance: bool = False
    crack_faces: bool = True

    def __post_init__(self):
        object.__setattr__(self, "load_model", chosen("load_model", self.load_model, AbstractLoadModel,
                                                      LOAD_MODELS))
        if not 0 < self.load_relaxation <= 1:
            raise ValueError(f"load_relaxation must be in (0, 1], got {self.load_relaxation}")
