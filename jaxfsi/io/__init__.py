"""What a run leaves behind: its folder of frames, records and summary (:mod:`.folder`),
its ParaView files (:mod:`.vtk`) and checkpoints (:mod:`.checkpoint`)."""

from .folder import Run as Run
from .folder import Writer as Writer
from .folder import load as load
