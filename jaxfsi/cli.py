"""The ``jaxfsi`` command: ``jaxfsi list``, ``jaxfsi run SCENE [options]`` and ``jaxfsi
calibrate CASE [options]``."""

import argparse
import inspect
import json
import sys
from pathlib import Path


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
    top = argparse.ArgumentParser(prog="jaxfsi", description=__doc__)
    sub = top.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="print the built-in scenes")
    run = sub.add_parser("run", help="run a built-in scene, write summary.json and figures")
    run.add_argument("scene")
    run.add_argument("--dx", type=float, help="particle spacing [m]")
    run.add_argument("--t-end", type=float, help="end time [s] (default: the scene's)")
    run.add_argument("--out", default="out", help="output folder (default: out)")
    run.add_argument("--x64", action="store_true", help="float64 (default float32)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                     help="any keyword of the scene function (repeatable)")
    cal = sub.add_parser("calibrate", help="fit a parameter to a record by gradient descent (float64), "
                                           "write calibration.json and a figure")
    cal.add_argument("case", help="cantilever, hydrostatic-plate, elastic-gate, dam-break or antoci-gate")
    cal.add_argument("--out", default="out", help="output folder (default: out)")
    cal.add_argument("--start-factor", type=float, default=0.5,
                     help="start at this factor times the true (or literature) value (default 0.5)")
    cal.add_argument("--max-iterations", type=int, default=30)
    return top


def main(argv=None):
    args = parser().parse_args(argv)

    import jax

    if getattr(args, "x64", False) or args.command == "calibrate":
        jax.config.update("jax_enable_x64", True)
    if args.command == "calibrate":
        return _calibrate(args)
    if args.command == "list":
        from . import scenes

        for name, function in scenes.REGISTRY.items():
            doc = (function.__doc__ or "").strip().splitlines()[0]
            print(f"{name:20s} {doc}")
        return 0
    return _run(args)


def _run(args):
    """``jaxfsi run``: the scene's run, its ``summary.json`` and figures."""
    from . import plot, scenes
    from .driver import simulate
    from .errors import CapacityError, SimulationError

    if args.scene not in scenes.REGISTRY:
        raise SystemExit(f"unknown scene {args.scene!r}; the scenes are: {', '.join(scenes.REGISTRY)}")
    function = scenes.REGISTRY[args.scene]
    kwargs = scene_kwargs(function, args.set)
    if args.dx is not None:
        if not args.dx > 0:
            raise SystemExit(f"--dx must be positive, got {args.dx}")
        # A solid scene's spacing is its cover's mesh size.
        key = "dx" if "dx" in inspect.signature(function).parameters else "mesh_size"
        kwargs[key] = args.dx
    if args.t_end is not None and not args.t_end > 0:
        raise SystemExit(f"--t-end must be positive, got {args.t_end}")
    try:
        scene = function(**kwargs)
    except (ValueError, TypeError) as err:
        raise SystemExit(f"{args.scene}: {err}") from None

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
        result = simulate(scene, t_end=args.t_end, progress=not args.no_progress and None)
    except (SimulationError, CapacityError) as err:
        summary = {"scene": args.scene, "finite": isinstance(err, CapacityError), "error": str(err)}
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        print(f"error: {err}", file=sys.stderr)
        return 1
    (out / "summary.json").write_text(json.dumps(result.summary, indent=2))
    figures = plot.write_figures(scene, result, out)
    s = result.summary
    rate = f", {s['particle_steps_per_s']:.3g} particle-steps/s" if s["n_fluid"] else ""
    print(f"{s['n_steps']} steps in {s['run_s']:.1f} s (+{s['compile_s']:.1f} s compile){rate}",
          file=sys.stderr)
    for key, value in s["metrics"].items():
        print(f"  {key} = {value}")
    print(f"wrote {out / 'summary.json'} and {', '.join(figures)}", file=sys.stderr)
    return 0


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
