"""The jaxfsi command: list the built-in scenes, show one's options, run one (or run again
the run a summary.json records), or calibrate a parameter against a record."""

import argparse
import inspect
import json
import os
import sys
from pathlib import Path

from .docstrings import option_units, plain, summary_line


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
    show.add_argument("--case", action="store_true", help="print the scene's case file instead (TOML)")
    run = sub.add_parser("run", help="run a built-in scene, write summary.json and figures")
    run.add_argument("scene", nargs="?", help="a built-in scene (jaxfsi list) or a case file (CASE.toml)")
    run.add_argument("--from", dest="from_summary", metavar="SUMMARY",
                     help="run again the run a summary.json records (its scene, options, end and precision)")
    run.add_argument("--dx", type=float, help="particle spacing [m]")
    run.add_argument("--t-end", type=float, help="end time [s] (default: the scene's)")
    run.add_argument("--out", default="out", help="output folder (default: out)")
    run.add_argument("--x64", action="store_true", help="float64 (default float32)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar or progress lines")
    run.add_argument("--probe", action="append", default=[], metavar="KIND:NAME=x,y",
                     help="a gauge at (x, y) [m], recorded every step into probes.csv: KIND p (pressure), "
                          "v (velocity), rho (density) of the fluid, u (displacement) and s (stress) of "
                          "the solid (repeatable)")
    run.add_argument("--vtk", action="store_true",
                     help="also write each frame as VTK files and run.pvd, the series ParaView opens")
    run.add_argument("--checkpoint-every", type=float, metavar="T",
                     help="write a checkpoint every T [s] of simulated time (jaxfsi resume continues it)")
    run.add_argument("--no-cache", action="store_true",
                     help="do not use the persistent compilation cache (~/.cache/jaxfsi/jax)")
    run.add_argument("--animate", action="store_true", help="also write animation.gif (or .mp4) of the run")
    animate = sub.add_parser("animate", help="write an animation of a run's frames (MP4 with ffmpeg, "
                                               "else GIF)")
    animate.add_argument("out", help="the run's output folder")
    animate.add_argument("--output", help="the file (default: OUT/animation.mp4, or .gif without ffmpeg)")
    animate.add_argument("--fps", type=int, default=10, help="frames per second (default 10)")
    resume = sub.add_parser("resume", help="continue a run from its last checkpoint (--checkpoint-every)")
    resume.add_argument("out", help="the run's output folder")
    resume.add_argument("--no-progress", action="store_true", help="no progress bar or progress lines")
    resume.add_argument("--no-cache", action="store_true", help="do not use the persistent compilation cache")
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

    if args.command in ("run", "resume"):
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
        if args.case:
            from .io.case import case_text

            _scene_function(args.scene)
            print(case_text(args.scene), end="")
            return 0
        return _show(args.scene)
    if args.command == "resume":
        return _resume(args)
    if args.command == "animate":
        return _animate(args.out, args.output, args.fps)
    return _run(args)


def _animate(out, output=None, fps=10):
    """``jaxfsi animate OUT``: the animation of the run's frames."""
    from . import plot
    from .io import load

    try:
        run = load(out)
    except FileNotFoundError as err:
        raise SystemExit(f"jaxfsi animate: {err}") from None
    if not fps > 0:
        raise SystemExit(f"--fps must be positive, got {fps}")
    path = plot.animate(run, output or Path(out) / "animation.mp4", fps=fps)
    print(f"wrote {path} ({len(run.frames['t'])} frames)", file=sys.stderr)
    return 0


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


def _recorded(run: dict, source: str) -> tuple[str, dict]:
    """The built-in scene and options a run's record (``summary.json``'s or a
    checkpoint's ``"run"``) gives, refused where they cannot be rebuilt."""
    if run.get("scene") is None or run.get("options") is None:
        raise SystemExit(f"{source}: the run was not of a built-in scene; it cannot be rebuilt")
    objects = [k for k, v in run["options"].items() if isinstance(v, dict)]
    if objects:
        raise SystemExit(f"{source}: options {objects} were objects, not values; build that scene in Python")
    return run["scene"], dict(run["options"])


def _recorded_run(args):
    """``run --from SUMMARY`` and ``resume DIR``: the scene, options, end and precision
    they record, into ``args`` (``args.options``: the scene's keywords)."""
    args.options, args.n_steps = {}, None
    if args.command == "resume":
        from .io import checkpoint

        try:
            meta = checkpoint.meta(args.out)
        except FileNotFoundError as err:
            raise SystemExit(f"jaxfsi resume: {err}") from None
        args.scene, args.options = _recorded(meta["run"], f"resume {args.out}")
        args.probe = list(meta["run"].get("probes", []))
        args.x64 = meta["run"]["precision"] == "float64"
        return
    args.case = None
    if args.from_summary is None:
        if args.scene is None:
            raise SystemExit("jaxfsi run: name a scene (jaxfsi list) or give --from SUMMARY")
        if args.scene.endswith(".toml"):
            _case_run(args)
        return
    if args.scene is not None:
        raise SystemExit("jaxfsi run: give a scene or --from SUMMARY, not both")
    try:
        run = json.loads(Path(args.from_summary).read_text())["run"]
    except (OSError, ValueError, KeyError) as err:
        raise SystemExit(f"--from {args.from_summary}: not a jaxfsi summary.json ({err})") from None
    args.scene, args.options = _recorded(run, f"--from {args.from_summary}")
    args.probe = list(run.get("probes", [])) + args.probe
    if args.t_end is None:
        args.t_end = run["t_end_s"]
        args.n_steps = run["n_steps"] if run["t_end_s"] is None else None
    args.x64 = args.x64 or run["precision"] == "float64"


def _case_run(args):
    """``run CASE.toml``: the case read and checked (a mistake exits naming its key and
    line); its end, precision and probes into ``args``."""
    from .io.case import Case, CaseError

    try:
        args.case = Case(args.scene)
    except (OSError, CaseError) as err:
        raise SystemExit(f"jaxfsi run: {err}") from None
    case = args.case
    if args.t_end is None:
        args.t_end, args.n_steps = case.t_end, case.n_steps
    args.x64 = args.x64 or case.precision == "float64"
    args.probe = case.probes + args.probe
    case.probes = []  # added once, with the command line's


def _scene(args):
    """The scene ``jaxfsi run`` or ``resume`` builds, from its name (or case file), options
    and flags."""
    if getattr(args, "case", None) is not None:
        scene = _built(args.scene, args.case.build)
        return _added_probes(scene, args.probe)
    function = _scene_function(args.scene)
    kwargs = {**args.options, **scene_kwargs(function, getattr(args, "set", []))}
    if getattr(args, "dx", None) is not None:
        if not args.dx > 0:
            raise SystemExit(f"--dx must be positive, got {args.dx}")
        # A solid scene's spacing is its cover's mesh size.
        key = "dx" if "dx" in inspect.signature(function).parameters else "mesh_size"
        kwargs[key] = args.dx
    return _added_probes(_built(args.scene, lambda: function(**kwargs)), getattr(args, "probe", None))


def _added_probes(scene, given):
    """The scene with the ``--probe`` probes; its size said."""
    if given:
        from . import probes

        try:
            scene = probes.added(scene, given)
        except ValueError as err:
            raise SystemExit(f"--probe: {err}") from None
    name = scene.get("registered") or scene.name
    if scene.fluid is not None:
        print(f"{name}: {scene.n_fluid} fluid and {scene.fluid.structure.n_wall} wall particles, "
              f"dt = {scene.dt:.3g} s", file=sys.stderr)
    else:
        step = f"dt = {scene.dt:.3g} s" if scene.dt else "static"
        print(f"{name}: {scene.solid.n_patches} physical patches, {scene.solid.cover.n_elements} "
              f"manifold elements, {step}", file=sys.stderr)
    return scene


#: particle-steps/s a 2-core CPU makes of a dam break in float32 (the order of
#: benchmarks/results/fluid_throughput.md's 0.6-0.8e6): for the estimate before a run only
RATE_2_CORES = 7e5


def _size(scene, t_end, n_steps) -> str:
    """The run's size and a time estimate, said before it compiles: the steps, the memory
    of the particles and neighbour lists, and the time at :data:`RATE_2_CORES`."""
    from .driver import steps

    _, n, _ = steps(scene, t_end, n_steps)
    S = scene.fluid.structure
    rows = S.n_fluid + S.n_wall
    memory = rows * (S.spec.max_neighbors * 4 + 64) + S.spec.cell_capacity * 4 * rows
    work = scene.n_fluid * n
    return (f"  {n} steps, {work:.3g} particle-steps, about {memory / 2**20:.0f} MiB of particle and "
            f"neighbour arrays; at {RATE_2_CORES:.0e} particle-steps/s (2 CPU cores, float32) about "
            f"{work / RATE_2_CORES / 60:.1f} min")


def _run(args):
    """``jaxfsi run``: the scene's run, its ``summary.json`` and figures."""
    from .driver import simulate

    if args.t_end is not None and not args.t_end > 0:
        raise SystemExit(f"--t-end must be positive, got {args.t_end}")
    if args.checkpoint_every is not None and not args.checkpoint_every > 0:
        raise SystemExit(f"--checkpoint-every must be positive, got {args.checkpoint_every}")
    out = _writable(args.out)
    scene = _scene(args)
    if scene.fluid is not None:
        print(_size(scene, args.t_end, args.n_steps), file=sys.stderr)
    return _report(scene, out, lambda: simulate(
        scene, t_end=args.t_end, n_steps=args.n_steps, progress=not args.no_progress, out=out, vtk=args.vtk,
        checkpoint_every=args.checkpoint_every, command=args.argv), animate=args.animate)


def _resume(args):
    """``jaxfsi resume DIR``: the run continued from its last checkpoint."""
    from .driver import resume

    scene = _scene(args)
    return _report(scene, Path(args.out), lambda: resume(args.out, scene, progress=not args.no_progress,
                                                         command=args.argv))


def _writable(path) -> Path:
    """The output folder, created; refused with a message where it cannot be written."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".jaxfsi-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise SystemExit(f"--out {path}: cannot write there ({err.strerror or err})") from None
    return out


def _report(scene, out: Path, run, animate=False) -> int:
    """Do ``run()``; write the figures and print the metrics, or report the stop (exit
    1 for a guard or a capacity, 130 for SIGINT, 143 for SIGTERM)."""
    from . import plot
    from .errors import CapacityError, SimulationError, Stopped

    try:
        result = run()
    except (SimulationError, CapacityError, Stopped) as err:
        print(f"error: {err}" if not isinstance(err, Stopped) else str(err), file=sys.stderr)
        done = err.result.summary["n_steps"]
        print(f"wrote {out / 'summary.json'}, frames/ and records/ up to step {done}", file=sys.stderr)
        return {"SIGINT": 130, "SIGTERM": 143}.get(getattr(err, "signal", None), 1)
    from . import probes

    figures = plot.write_figures(scene, result, out) + probes.write(scene, result.records, out)
    s = result.summary
    rate = f", {s['particle_steps_per_s']:.3g} particle-steps/s" if s["n_fluid"] else ""
    print(f"{s['n_steps']} steps in {s['run_s']:.1f} s (+{s['compile_s']:.1f} s compile){rate}",
          file=sys.stderr)
    for key, value in s["metrics"].items():
        why = f" ({s['unavailable'][key]})" if key in s["unavailable"] else ""
        print(f"  {key} = {value}" if value is not None else f"  {key} = null{why}")
    print(f"wrote {out / 'summary.json'} and {', '.join(figures)}", file=sys.stderr)
    if animate:
        _animate(out)
    return 0


def _built(name, build):
    """The scene ``build()`` makes; one that needs float64 gets it, said so (a refusal of
    its input exits naming it)."""
    import jax

    from .errors import NeedsFloat64

    try:
        return build()
    except NeedsFloat64 as err:
        if jax.config.jax_enable_x64:
            raise SystemExit(f"{name}: {err}") from None
        print(f"{name} needs float64 ({err}): running in float64", file=sys.stderr)
        jax.config.update("jax_enable_x64", True)
        return _built(name, build)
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
