"""What every benchmark records beside its figures, and where it writes them: when and on
what it ran (:func:`provenance`), timings side by side (:func:`interleaved`), and its
result files ``benchmarks/results/NAME.json`` and ``NAME.md`` (:func:`save`)."""

import argparse
import datetime
import json
import os
import platform
import subprocess
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def provenance() -> dict:
    """``date``, ``machine`` (host, processor, cpus, the JAX backend) and ``jax_version``."""
    import jax

    return {"date": datetime.datetime.now().isoformat(timespec="seconds"),
            "machine": f"{platform.node()} {platform.processor() or platform.machine()}, "
                       f"{os.cpu_count()} cpus, {jax.devices()[0].platform}",
            "jax_version": jax.__version__}


def interleaved(timers: dict, repeats: int) -> dict:
    """Each timer's readings, ``repeats`` each, the timers called in turn so that all see
    the same machine (these VMs are noisy): ``{name: [reading, ...]}``."""
    readings = {name: [] for name in timers}
    for _ in range(repeats):
        for name, timed in timers.items():
            readings[name].append(timed())
    return readings


def json_lines(command, timeout, env=None):
    """Run ``command`` (a worker process) and read the JSON objects it printed, one a line:
    ``(objects, why)``, ``why`` the last line of its error output (or its exit code, or the
    timeout) where it failed, else None. A run that timed out keeps what it printed."""
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                              env=None if env is None else {**os.environ, **env})
        out, why = done.stdout, None
        if done.returncode:
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:]
            why = f"exit code {done.returncode}" + (f" ({tail[0]})" if tail else "")
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else exc.stdout or ""
        why = f"timed out after {timeout} s"
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")], why


def save(name: str, result: dict, lines=None, directory=RESULTS, show=False) -> None:
    """Write ``result`` to ``NAME.json`` and, given, the markdown ``lines`` to ``NAME.md``
    (in ``directory``, ``benchmarks/results`` unless given); ``show``: print the lines too."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / f"{name}.json").write_text(json.dumps(result, indent=2))
    if lines is not None:
        (directory / f"{name}.md").write_text("\n".join(lines) + "\n")
        if show:
            print("\n".join(lines))


def dam_break_steps(description: str):
    """The command line of a benchmark that times steps of the dam break: ``(quick,
    resolution per H, steps, repeats)``, ``--quick`` H/25, 200 steps, 2 repeats (else H/50,
    1000, 3)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--quick", action="store_true", help="H/25, 200 steps, 2 repeats")
    quick = parser.parse_args().quick
    return (quick, 25, 200, 2) if quick else (quick, 50, 1000, 3)
