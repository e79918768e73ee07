"""``python -m jaxfsi``: the ``jaxfsi`` command."""

import sys

from .cli import main

sys.exit(main())
