"""jaxfsi: differentiable 2D fluid-structure interaction in JAX (WCSPH + NMM)."""

from importlib.metadata import PackageNotFoundError, version

from . import blas
from . import scenes as scenes
from .driver import resume as resume
from .driver import rollout as rollout
from .driver import simulate as simulate
from .errors import CapacityError as CapacityError
from .errors import SimulationError as SimulationError
from .errors import Stopped as Stopped
from .io import load as load
from .nmm.elastic import Material as Material
from .nmm.model import SolidModel as SolidModel
from .options import InterfaceOptions as InterfaceOptions
from .options import SearchOptions as SearchOptions
from .options import SPHOptions as SPHOptions
from .params import Params as Params
from .scene import Scene as Scene
from .scene import make_scene as make_scene
from .scene import make_solid_scene as make_solid_scene
from .scene import rectangle as rectangle
from .sph.integrators import Leapfrog as Leapfrog
from .sph.integrators import Symplectic as Symplectic
from .sph.kernels import CubicSpline as CubicSpline
from .sph.kernels import ModifiedGaussian as ModifiedGaussian
from .sph.kernels import WendlandC2 as WendlandC2
from .sph.observers import KineticEnergy as KineticEnergy
from .sph.observers import PressureProbe as PressureProbe
from .sph.observers import SurgeFront as SurgeFront
from .sph.walls import DummyParticles as DummyParticles
from .sph.walls import VirtualParticles as VirtualParticles
from .step import State as State
from .step import initial_state as initial_state
from .summary import Result as Result

blas.limit(blas.threads_from_environment())

try:
    __version__ = version("jaxfsi")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"
