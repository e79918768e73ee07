"""What every benchmark records beside its figures, and where it writes them: when and on
what it ran (:func:`provenance`), and its result files ``benchmarks/results/NAME.json``
and ``NAME.md`` (:func:`save`)."""

import datetime
import json
import os
import platform
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def provenance() -> dict:
    """``date``, ``machine`` (host, processor, cpus, the JAX backend) and ``jax_version``."""
    import jax

    return {"date": datetime.datetime.now().isoformat(timespec="seconds"),
            "machine": f"{platform.node()} {platform.processor() or platform.machine()}, "
                       f"{os.cpu_count()} cpus, {jax.devices()[0].platform}",
            "jax_version": jax.__version__}


def save(name: str, result: dict, lines=None, directory=RESULTS) -> None:
    """Write ``result`` to ``NAME.json`` and, given, the markdown ``lines`` to ``NAME.md``
    (in ``directory``, ``benchmarks/results`` unless given)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / f"{name}.json").write_text(json.dumps(result, indent=2))
    if lines is not None:
        (directory / f"{name}.md").write_text("\n".join(lines) + "\n")
