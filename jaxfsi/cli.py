"""The jaxfsi command: list the built-in scenes, show one's options, run one (or run again
the run a summary.json records), or calibrate a parameter against a record."""

import argparse
import inspect
import json
import os
import re
import sys
from pathlib import Path


def plain(text: str) -> str:
    """Docstring text without its reStructuredText markup (``code``, :role:`target`)."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", lambda m: m.group(1).rsplit(".", 1)[-1], text)
    return re.sub(r"``([^`]+)``", r"\1", text)


def summary_line(function) -> str:
    """The first paragraph of a function's docstring (whole sentences), on one line, plain."""
    return plain(" ".join(inspect.getdoc(function).split("\n\n")[0].split()))


def option_units(function) -> dict:
    """Each keyword's unit as its docstring gives it (the first [unit] within a few words
    after the keyword's name), where it does."""
    doc = plain(inspect.getdoc(function))
    units = {}
    for name in inspect.signature(function).parameters:
        match = re.search(rf"\b{re.escape(name)}\b[^\[\].;,]{{0,40}}?\[([^\]]+)\]", doc)
        if match:
            units[name] = match.group(1)
    return units


def _parse_value(text, default):
    """A ``--set`` value, typed after the keyword's default (bool, int, float, str)."""
    if isinstance(default, bool) or text.lower() in ("true", "false"):
        if text.lower() not in ("true", "false", "1", "0"):
            raise ValueError(f"expected true or false, got {text!r}")
        return text.lower() in ("true", "1")
    if isinstance(default, int) and not isinstance(default, bool):
        return int(text)
    if isinstance(default, float):
        return float(text)
    if isinstance(default, str):
        return text
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def scene_kwargs(function, assignments):
    """Keyword arguments for a scene function from ``NAME=VALUE`` strings, checked
    against its signature."""
    signature = inspect.signature(function)
    kwargs = {}
    for item in assignments:
        if "=" not in item:
            raise SystemExit(f"--set expects NAME=VALUE, got {item!r}")
        name, text = item.split("=", 1)
        if name not in signature.parameters:
            options = ", ".join(signature.parameters)
            raise SystemExit(f"unknown option {name!r} for this scene; its options are: {options}")
        try:
            kwargs[name] = _parse_value(text, signature.parameters[name].default)
        except ValueError as err:
            raise SystemExit(f"--set {name}: {err}") from None
    return kwargs


def parser() -> argparse.ArgumentParser:
    """The ``jaxfsi`` command's argument parser (its subcommands and flags)."""
    from . import __version__

    top = argparse.ArgumentParser(prog="jaxfsi", description=__doc__)
    top.add_argument("--version", action="version", version=f"jaxfsi {__version__}")
    sub = top.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="print the built-in scenes")
    show = sub.add_parser("show", help="print a scene's options, their defaults and units")
    show.add_argument("scene")
    run = sub.add_parser("run", help="run a built-in scene, write summary.json and figures")
    run.add_argument("scene", nargs="?", help="a built-in scene (jaxfsi list)")
    run.add_argument("--from", dest="from_summary", metavar="SUMMARY",
                     help="run again the run a summary.json records (its scene, options, end and precision)")
    run.add_argument("--dx", type=float, help="particle spacing [m]")
    run.add_argument("--t-end", type=float, help="end time [s] (default: the scene's)")
    run.add_argument("--out", default="out", help="output folder (default: out)")
    run.add_argument("--x64", action="store_true", help="float64 (default float32)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar or progress lines")
    run.add_argument("--no-cache", action="store_true",
                     help="do not use the persistent compilation cache (~/.cache/jaxfsi/jax)")
    run.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                     help="any keyword of the scene function (repeatable; jaxfsi show SCENE lists them)")
    cal = sub.add_parser("calibrate", help="fit a parameter to a record by gradient descent (float64), "
                                           "write calibration.json and a figure")
    cal.add_argument("case", help="cantilever, hydrostatic-plate, elastic-gate, dam-break or antoci-gate")
    cal.add_argument("--out", default="out", help="output folder (default: out)")
    cal.add_argument("--start-factor", type=float, default=0.5,
                     help="start at this factor times the true (or literature) value (default 0.5)")
    cal.add_argument("--max-iterations", type=int, default=30)
    return top


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser().parse_args(argv)
    args.argv = ["jaxfsi", *argv]

    import jax

    if args.command == "run":
        _recorded_run(args)
        if not args.no_cache:
            _persistent_cache()
    if getattr(args, "x64", False) or args.command == "calibrate":
        jax.config.update("jax_enable_x64", True)
    if args.command == "calibrate":
        return _calibrate(args)
    if args.command == "list":
        from . import scenes

        for name, function in scenes.REGISTRY.items():
            print(f"{name:20s} {summary_line(function)}")
        return 0
    if args.command == "show":
        return _show(args.scene)
    return _run(args)


def _persistent_cache():
    """JAX's persistent compilation cache, so that a run's compile is paid once a machine
    (where JAX_COMPILATION_CACHE_DIR is not set already)."""
    import jax

    if not os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        jax.config.update("jax_compilation_cache_dir", str(Path.home() / ".cache" / "jaxfsi" / "jax"))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def _scene_function(name):
    from . import scenes

    if name not in scenes.REGISTRY:
        raise SystemExit(f"unknown scene {name!r}; the scenes are: {', '.join(scenes.REGISTRY)}")
    return scenes.REGISTRY[name]


def _show(name):
    """``jaxfsi show SCENE``: its description, then each option with its default and unit."""
    function = _scene_function(name)
    print(f"{name}: {plain(inspect.getdoc(function))}\n")
    units = option_units(function)
    print("options (jaxfsi run " + name + " --set NAME=VALUE):")
    for option, parameter in inspect.signature(function).parameters.items():
        default = "(computed)" if parameter.default is None else repr(parameter.default)
        unit = f"  [{units[option]}]" if option in units else ""
        print(f"  {option:18s} {default}{unit}")
    return 0


def _recorded_run(args):
    """``run --from SUMMARY``: the scene, options, end and precision it records, into
    ``args`` (``args.options``: the scene's keywords)."""
    args.options = {}
    if args.from_summary is None:
        if args.scene is None:
            raise SystemExit("jaxfsi run: name a scene (jaxfsi list) or give --from SUMMARY")
        return
    if args.scene is not None:
        raise SystemExit("jaxfsi run: give a scene or --from SUMMARY, not both")
    try:
        run = json.loads(Path(args.from_summary).read_text())["run"]
    except (OSError, ValueError, KeyError) as err:
        raise SystemExit(f"--from {args.from_summary}: not a jaxfsi summary.json ({err})") from None
    if run.get("scene") is None or run.get("options") is None:
        raise SystemExit(f"--from {args.from_summary}: the run was not of a built-in scene; "
                         "it cannot be rebuilt")
    objects = [k for k, v in run["options"].items() if isinstance(v, dict)]
    if objects:
        raise SystemExit(f"--from {args.from_summary}: options {objects} were objects, not values; "
                         "build that scene in Python")
    args.scene, args.options = run["scene"], dict(run["options"])
    if args.t_end is None:
        args.t_end = run["t_end_s"]
        args.n_steps = run["n_steps"] if run["t_end_s"] is None else None
    args.x64 = args.x64 or run["precision"] == "float64"


def _run(args):
    """``jaxfsi run``: the scene's run, its ``summary.json`` and figures."""
    from . import plot
    from .driver import simulate
    from .errors import CapacityError, SimulationError, Stopped

    function = _scene_function(args.scene)
    kwargs = {**args.options, **scene_kwargs(function, args.set)}
    if args.dx is not None:
        if not args.dx > 0:
            raise SystemExit(f"--dx must be positive, got {args.dx}")
        # A solid scene's spacing is its cover's mesh size.
        key = "dx" if "dx" in inspect.signature(function).parameters else "mesh_size"
        kwargs[key] = args.dx
    if args.t_end is not None and not args.t_end > 0:
        raise SystemExit(f"--t-end must be positive, got {args.t_end}")
    scene = _built(args.scene, function, kwargs)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if scene.fluid is not None:
        print(f"{args.scene}: {scene.n_fluid} fluid and {scene.fluid.structure.n_wall} wall particles, "
              f"dt = {scene.dt:.3g} s", file=sys.stderr)
    else:
        step = f"dt = {scene.dt:.3g} s" if scene.dt else "static"
        print(f"{args.scene}: {scene.solid.n_patches} physical patches, {scene.solid.cover.n_elements} "
              f"manifold elements, {step}", file=sys.stderr)
    try:
        result = simulate(scene, t_end=args.t_end, n_steps=getattr(args, "n_steps", None),
                          progress=not args.no_progress, out=out, command=args.argv)
    except (SimulationError, CapacityError, Stopped) as err:
        print(f"error: {err}" if not isinstance(err, Stopped) else str(err), file=sys.stderr)
        done = err.result.summary["n_steps"]
        print(f"wrote {out / 'summary.json'}, frames/ and records/ up to step {done}", file=sys.stderr)
        return {"SIGINT": 130, "SIGTERM": 143}.get(getattr(err, "signal", None), 1)
    figures = plot.write_figures(scene, result, out)
    s = result.summary
    rate = f", {s['particle_steps_per_s']:.3g} particle-steps/s" if s["n_fluid"] else ""
    print(f"{s['n_steps']} steps in {s['run_s']:.1f} s (+{s['compile_s']:.1f} s compile){rate}",
          file=sys.stderr)
    for key, value in s["metrics"].items():
        why = f" ({s['unavailable'][key]})" if key in s["unavailable"] else ""
        print(f"  {key} = {value}" if value is not None else f"  {key} = null{why}")
    print(f"wrote {out / 'summary.json'} and {', '.join(figures)}", file=sys.stderr)
    return 0


def _built(name, function, kwargs):
    """The scene, built; one that needs float64 gets it, said so (a refusal of its input
    exits naming it)."""
    import jax

    from .errors import NeedsFloat64

    try:
        return function(**kwargs)
    except NeedsFloat64 as err:
        if jax.config.jax_enable_x64:
            raise SystemExit(f"{name}: {err}") from None
        print(f"{name} needs float64 ({err}): running in float64", file=sys.stderr)
        jax.config.update("jax_enable_x64", True)
        return _built(name, function, kwargs)
    except (ValueError, TypeError) as err:
        raise SystemExit(f"{name}: {err}") from None


def _calibrate(args):
    """``jaxfsi calibrate``: the case's fit, its ``calibration.json`` and figure."""
    from . import cases, plot

    if args.case not in cases.CASES:
        raise SystemExit(f"unknown case {args.case!r}; the cases are: {', '.join(cases.CASES)}")
    if not args.start_factor > 0:
        raise SystemExit(f"--start-factor must be positive, got {args.start_factor}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def show(entry):
        values = ", ".join(f"{k} = {v:.6g}" for k, v in entry["values"].items())
        print(f"iteration {entry['iteration']}: loss {entry['loss']:.3e}, {values}", file=sys.stderr)

    result = cases.run(args.case, args.start_factor, max_iterations=args.max_iterations, callback=show)
    (out / "calibration.json").write_text(json.dumps(result, indent=2))
    plot.calibration(result, out / "calibration.png")
    error = "" if result["rel_error"] is None else f" (relative error {result['rel_error']:.2e})"
    print(f"{result['parameter']}: {result['initial']:.6g} -> {result['final']:.6g}{error} in "
          f"{result['iterations']} iterations", file=sys.stderr)
    print(f"wrote {out / 'calibration.json'} and calibration.png", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
