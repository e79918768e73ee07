"""What a run leaves behind: its folder of frames, records and summary (:mod:`.folder`)."""

from .folder import Run as Run
from .folder import Writer as Writer
from .folder import load as load
