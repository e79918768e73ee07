"""What reproduces a run: the built-in scene and its options, the end, the precision,
the command line, the versions and the host (``summary.json``'s ``"run"``)."""

import platform
import sys

import jax
import numpy as np

from .scene import Scene


def options(scene: Scene) -> dict | None:
    """The keywords a built-in scene was built with (every one, defaults included), or
    None for a scene built otherwise."""
    recorded = scene.get("options")
    return None if recorded is None else {name: _plain(value) for name, value in recorded}


def _plain(value):
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    return {"object": repr(value)}  # a kernel, a material: named, not rebuilt from JSON


def versions() -> dict:
    """The versions of jaxfsi, JAX, jaxlib, NumPy and Python."""
    import jaxlib

    from . import __version__

    return {"jaxfsi": __version__, "jax": jax.__version__, "jaxlib": jaxlib.__version__,
            "numpy": np.__version__, "python": platform.python_version()}


def host() -> dict:
    """The machine: its name, system, processor count and JAX's device."""
    import os

    device = jax.devices()[0]
    return {"name": platform.node(), "system": platform.platform(), "cpus": os.cpu_count(),
            "device": f"{device.platform}:{device.device_kind}", "n_devices": jax.device_count()}


def record(scene: Scene, *, t_end: float | None, n_steps: int, dt: float, command=None) -> dict:
    """``summary.json``'s ``"run"``: enough to run it again (``jaxfsi run --from``)."""
    from .probes import text

    return {"scene": scene.get("registered"), "options": options(scene),
            "probes": [text(p) for p in scene.get("probes", ())],
            "dx": None if scene.fluid is None else scene.fluid.structure.dx,
            "t_end_s": t_end, "n_steps": n_steps, "dt_s": dt,
            "precision": "float64" if jax.config.jax_enable_x64 else "float32",
            "command": list(sys.argv) if command is None else list(command),
            "versions": versions(), "host": host()}
