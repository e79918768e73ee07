"""The NMM-SPH coupling (paper section 4): the virtual particles on a solid's wetted
boundary (:mod:`.virtual`) and what passes between the fluid and the solid each step
(:mod:`.exchange`)."""

from . import exchange as exchange
from . import virtual as virtual
from .virtual import LOAD_MODELS as LOAD_MODELS
from .virtual import AbstractLoadModel as AbstractLoadModel
from .virtual import Interface as Interface
from .virtual import Loads as Loads
from .virtual import PressureLoads as PressureLoads
from .virtual import ReactionLoads as ReactionLoads
from .virtual import added_mass as added_mass
from .virtual import generalised_force as generalised_force
from .virtual import impedance as impedance
from .virtual import in_pieces as in_pieces
from .virtual import initial_pieces as initial_pieces
from .virtual import initial_wall as initial_wall
from .virtual import interface as interface
from .virtual import pressure_loads as pressure_loads
from .virtual import virtual_wall as virtual_wall
from .virtual import with_crack_faces as with_crack_faces
