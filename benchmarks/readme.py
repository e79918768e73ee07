"""Regenerate the README's result blocks from ``benchmarks/results``: each block between
``<!-- results:NAME -->`` and ``<!-- /results:NAME -->`` becomes ``NAME.md`` (its title
line dropped) and, where ``NAME.png`` exists, the figure. Run it after a benchmark; the
blocks are never edited by hand (``tests/test_benchmarks.py`` checks that they match).

    python benchmarks/readme.py
"""

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
BLOCK = re.compile(r"(<!-- results:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /results:(?P=name) -->)", re.S)


def block(name: str) -> str:
    """The README text of results ``name``: its markdown without the title, then its figure."""
    lines = (RESULTS / f"{name}.md").read_text().splitlines()
    body = "\n".join(lines[1:] if lines and lines[0].startswith("# ") else lines).strip("\n") + "\n"
    if (RESULTS / f"{name}.png").exists():
        body += f"\n![{name}](benchmarks/results/{name}.png)\n"
    return body


def render(text: str) -> str:
    """``text`` with every results block regenerated."""
    return BLOCK.sub(lambda m: m.group(1) + block(m.group("name")) + m.group(4), text)


def main():
    readme = ROOT / "README.md"
    text = readme.read_text()
    names = [m.group("name") for m in BLOCK.finditer(text)]
    readme.write_text(render(text))
    print(f"README.md: regenerated {', '.join(names) or 'no'} result blocks", file=sys.stderr)


if __name__ == "__main__":
    main()
