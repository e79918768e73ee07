"""The README's main job, as a new user runs it: ``jaxfsi run dam-break`` (the paper's dam
break, H/50, float32, to t* = 7.5) from a cold compilation cache, timed whole, what it
prints kept; then ``jaxfsi animate`` of its frames, one picture of which is the docs'
animation frame. Writes ``main_job.json``/``.md`` and ``animation_frame.md``/``.png``.

    python benchmarks/main_job.py            # the main job itself
    python benchmarks/main_job.py --quick    # the same command to t_end = 0.05 s
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _results  # noqa: E402

KEYS = ("p1_rise_tstar_rel_error", "p1_mean_3_5_pstar_rel_error", "front_martin_moyce_rel_error",
        "wall_crossings")


def run(out: Path, quick: bool) -> dict:
    command = ["jaxfsi", "run", "dam-break", "--out", str(out)] + (["--t-end", "0.05"] if quick else [])
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(out / "jax-cache")}  # a cold cache
    t0 = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
    wall = time.perf_counter() - t0
    metrics = dict(re.findall(r"^  (\w+) = (\S+)", done.stdout, re.M))
    steps = re.search(r"^(\d+) steps in ([\d.]+) s \(\+([\d.]+) s compile\)", done.stderr, re.M)
    return {"command": " ".join(command[:3]) + ("" if not quick else " --t-end 0.05"), "wall_s": wall,
            "n_steps": int(steps.group(1)), "run_s": float(steps.group(2)),
            "compile_s": float(steps.group(3)), "printed": {k: metrics.get(k) for k in KEYS},
            "last_lines": done.stderr.strip().splitlines()[-2:]}


def frame(out: Path, results: Path) -> None:
    """The animation of the run and its last picture as ``animation_frame.png``."""
    from PIL import Image

    subprocess.run(["jaxfsi", "animate", str(out), "--output", str(out / "animation.gif")], check=True,
                   capture_output=True)
    movie = Image.open(out / "animation.gif")
    movie.seek(movie.n_frames - 1)
    movie.convert("RGB").save(results / "animation_frame.png")


def markdown(row: dict) -> list[str]:
    p = {k: f"{float(v):.2%}" if k.endswith("rel_error") else v for k, v in row["printed"].items()}
    return ["# The main job", "",
            f"`{row['command']}` on this machine ({row['machine']}, {row['precision']}) took "
            f"**{row['wall_s'] / 60:.1f} min** from a cold start: {row['n_steps']} steps in "
            f"{row['run_s']:.0f} s after a {row['compile_s']:.0f} s compile. It prints a progress line every "
            "tenth of the run (a bar on a terminal), then the metrics — P1's rise and plateau against "
            f"Buchner's measurement (relative errors {p['p1_rise_tstar_rel_error']} and "
            f"{p['p1_mean_3_5_pstar_rel_error']}), the surge front against Martin & Moyce "
            f"({p['front_martin_moyce_rel_error']}), particles across a wall ({p['wall_crossings']}) — and "
            "writes `summary.json`, frames, records and the figures."]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=_results.RESULTS)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) / "dam-break"
        row = {**run(out, args.quick), "precision": "float32", **_results.provenance()}
        frame(out, args.out)
    _results.save("main_job", row, markdown(row), directory=args.out, show=True)
    (args.out / "animation_frame.md").write_text(
        "# An animation frame\n\n"
        f"The last picture of `jaxfsi animate` of the frames of `{row['command']}`: the fluid coloured by "
        "pressure, rigid walls grey.\n")


if __name__ == "__main__":
    main()
