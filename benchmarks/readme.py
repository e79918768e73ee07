"""Regenerate the result blocks of the README and of every page in ``docs/`` from
``benchmarks/results``. A block lies between ``<!-- results:NAME -->`` and
``<!-- /results:NAME -->``; it becomes

- ``NAME.md`` (its title line dropped) and, where ``NAME.png`` exists, the figure, linked
  relative to the page (``benchmarks/results/NAME.png`` from the README,
  ``../benchmarks/results/NAME.png`` from ``docs/``, where the site's hook serves it:
  ``docs/hooks.py``);
- or, for ``headline``, the table of headline figures built from the results' JSON files
  (:func:`headline`).

Run it after a benchmark; the blocks are never edited by hand (``tests/test_benchmarks.py``
checks that regenerating them changes nothing, ``tests/test_docs.py`` that no figure
appears in a page outside them).

    python benchmarks/readme.py            # rewrite the blocks
    python benchmarks/readme.py --check    # exit 1, naming the pages, where a block is stale
"""

import argparse
import json
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
README = ROOT / "README.md"
DOCS = ROOT / "docs"
BLOCK = re.compile(r"(<!-- results:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /results:(?P=name) -->)", re.S)


def pages() -> list[Path]:
    """The pages whose blocks are generated: the README and every ``docs/**/*.md``."""
    return [README, *sorted(DOCS.rglob("*.md"))]


def _relative(target: Path, page: Path) -> str:
    return Path(os.path.relpath(target, page.parent)).as_posix()


def _load(name: str) -> dict:
    return json.loads((RESULTS / f"{name}.json").read_text())


def _docs_link(name: str, page: Path) -> str:
    """The link from ``page`` to the docs page ``docs/NAME.md``."""
    return _relative(DOCS / f"{name}.md", page)


def _percent(error) -> str:
    return "" if error is None else f"{100 * error:.2g} %"


def headline(page: Path = README) -> str:
    """The headline figures: each validation quantity's error at its finest resolution in
    the precision the accuracy study recommends (``error_vs_runtime.json``), and the
    costs of a step, a solve and a gradient against their references (the performance
    benchmarks' JSON files); each table links the docs page with the full results."""
    accuracy = _load("error_vs_runtime")
    lines = [f"Accuracy ([the study]({_docs_link('accuracy', page)}), {accuracy['date'][:10]}, "
             f"{accuracy['machine']}): each quantity at the finest resolution where it has an error, in the "
             "precision the study recommends for it.", "",
             "| scene | quantity | precision | resolution | error | against | run [s] |",
             "|---|---|---|---|---|---|---|"]
    for choice in accuracy["precision_table"]:
        precision = "float32" if choice["default"].startswith("float32") else "float64"
        ladder = [r for r in accuracy["rows"] if (r["scene"], r["quantity"], r["precision"]) ==
                  (choice["scene"], choice["quantity"], precision) and r["outcome"] == "stable"]
        rows = [r for r in ladder if r["error"] is not None]
        if not rows:
            continue
        row = min(rows, key=lambda r: r["resolution"])
        # no published figure: the error is against the finest rung (self-convergence)
        finer = [r for r in ladder if r["error"] is None and r["resolution"] < row["resolution"]]
        against = (f"the finest rung, {finer[0]['resolution_key']} {min(r['resolution'] for r in finer):g}"
                   if finer else "the reference")
        lines.append(f"| {row['scene']} | {row['quantity']} | {precision} | {row['resolution_key']} "
                     f"{row['resolution']:g} | {_percent(row['error'])} | {against} | {row['run_s']:.3g} |")

    perf = _docs_link("performance", page)
    fluid = _load("fluid_throughput")
    # the main job's resolution, run whole (else the fastest row from rest)
    main = [r for r in fluid["rows"]
            if r["case"] == "dam-break H/50, whole run" and r["precision"] == "float32"]
    fastest = main[0] if main else max((r for r in fluid["rows"] if "rebuild" not in r["case"]),
                                       key=lambda r: r["particle_steps_per_s"])
    coupled = _load("coupled_step")
    peers = _load("peers")
    finest = min(r["dx"] for r in peers["rows"] if r["outcome"] == "ran")
    at_finest = ", ".join(f"{r['code']} ({r.get('kernel', '?')}, {r['precision']}) "
                          f"{r['particle_steps_per_s']:.2g}"
                          for r in peers["rows"] if r["outcome"] == "ran" and r["dx"] == finest)
    solid = _load("solid_solve")
    ratios = [r["spsolve_over_step"] for r in solid["rows"]]
    sizes = [r["n_dof"] for r in solid["rows"]]
    gradient = _load("gradient_cost")
    exponents = ", ".join(f"{k} {v:.2f}" for k, v in gradient["memory_exponent"].items())
    pruning = _load("pruning")
    builder = ", ".join(f"{r['scene']} {r['ratio']:.3g}" for r in pruning["purpose_built"])
    lines += ["", f"Cost ([performance]({perf})):", "", "| figure | value |", "|---|---|",
              f"| fluid step, {fastest['case']} ({fastest['n_particles']} particles, "
              f"{fastest['precision']}) | "
              f"{fastest['particle_steps_per_s']:.3g} particle-steps/s |",
              f"| coupled step / rigid-wall step, {coupled['case']} ({coupled['n_patches']} NMM patches, "
              f"{coupled['precision']}) | {coupled['ratio']:.3g} |",
              f"| particle-steps/s beside the peers, Martin & Moyce column at dx {finest:g} m | "
              f"{at_finest} |",
              f"| scipy spsolve / NMM Newmark step, {min(sizes):,} to {max(sizes):,} DOFs | "
              f"{min(ratios):.3g} to {max(ratios):.3g} |",
              f"| builder's step / purpose-built step | {builder} |",
              f"| gradient memory ~ T^p, checkpointed: p | {exponents} |"]
    return "\n".join(lines) + "\n"


GENERATED = {"headline": headline}


def block(name: str, page: Path = README) -> str:
    """The text of the block ``name`` in ``page``: a results file's markdown without its
    title, then its figure linked relative to ``page``; or a generated table."""
    if name in GENERATED:
        return GENERATED[name](page)
    lines = (RESULTS / f"{name}.md").read_text().splitlines()
    body = "\n".join(lines[1:] if lines and lines[0].startswith("# ") else lines).strip("\n") + "\n"
    if (RESULTS / f"{name}.png").exists():
        body += f"\n![{name}]({_relative(RESULTS / f'{name}.png', page)})\n"
    return body


def render(text: str, page: Path = README) -> str:
    """``text`` (the content of ``page``) with every results block regenerated."""
    return BLOCK.sub(lambda m: m.group(1) + block(m.group("name"), Path(page)) + m.group(4), text)


def names(text: str) -> list[str]:
    """The result blocks of ``text``, in order."""
    return [m.group("name") for m in BLOCK.finditer(text)]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 where a block is stale")
    args = parser.parse_args(argv)
    stale = []
    for page in pages():
        text = page.read_text()
        new = render(text, page)
        label = page.relative_to(ROOT).as_posix()
        if new != text:
            stale.append(label)
            if not args.check:
                page.write_text(new)
        if names(text) and not args.check:
            print(f"{label}: regenerated {', '.join(names(text))}", file=sys.stderr)
    if args.check and stale:
        print(f"stale result blocks in {', '.join(stale)}: run python benchmarks/readme.py", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
