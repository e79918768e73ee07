"""The README and the documentation pages (``docs/``) as tests.

- Every ```python block runs: a page's blocks in order in one namespace, like a notebook
  (in this process: float64, as the whole suite; in a scratch working directory).
- Every ``jaxfsi ...`` command of a ```bash or ```console block parses with the command
  line's own parser, names a scene or case that exists and only options its scene
  function takes; scripts named (``python benchmarks/X.py``) exist. Nothing is run.
- The README starts with the two set-up commands and stays under 300 lines.
- Figures appear only inside the blocks ``benchmarks/readme.py`` generates from
  ``benchmarks/results`` (that regenerating them changes nothing is
  ``tests/test_benchmarks.py``'s check), and link files that exist.
- The site: every page is in ``mkdocs.yml``'s nav, and every module of the package has
  its API reference (``::: jaxfsi.MODULE`` in ``docs/api/``, each naming a module that
  exists). The site itself is built with ``--strict`` by ``.ci/run``.
"""

import importlib.util
import re
import shlex
import textwrap
from pathlib import Path

import jax
import pytest

from jaxfsi import cases, cli, scenes

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
PAGES = [README, *sorted(DOCS.rglob("*.md"))]
SET_UP = (
    "python3 -m venv .venv && . .venv/bin/activate && pip install -e . && "
    "jaxfsi run dam-break --out out/dam-break",
    'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test]" && python -m pytest -q',
)
FENCE = re.compile(r"^(?P<indent>[ ]*)```(?P<lang>[\w-]*)[^\n]*\n(?P<code>.*?)^(?P=indent)```[ ]*$",
                   re.M | re.S)
SHELL = ("bash", "console", "sh", "shell")
BLOCK = re.compile(r"<!-- results:(?P<name>[\w-]+) -->\n.*?<!-- /results:(?P=name) -->", re.S)
IMAGE = re.compile(r"!\[[^\]]*\]\((?P<path>[^)\s]+)\)")


def _label(page: Path) -> str:
    return page.relative_to(ROOT).as_posix()


def blocks(page: Path, languages) -> list[tuple[int, str]]:
    """``(line, code)`` of each fenced block of ``page`` in ``languages``, ``line`` the
    page's line of its first line of code."""
    text = page.read_text()
    found = []
    for m in FENCE.finditer(text):
        if m.group("lang") in languages:
            line = text.count("\n", 0, m.start("code")) + 1
            found.append((line, textwrap.dedent(m.group("code"))))
    return found


def _pages_with(languages):
    return [pytest.param(page, id=_label(page)) for page in PAGES if blocks(page, languages)]


@pytest.mark.parametrize("page", _pages_with(("python",)))
def test_python_examples_run(page, tmp_path, monkeypatch):
    """The page's ```python blocks, in order, in one namespace; each compiled with the
    page's line numbers, so that a traceback points into the page."""
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__docs__"}
    for line, code in blocks(page, ("python",)):
        exec(compile("\n" * (line - 1) + code, str(page), "exec"), namespace)
    # the suite's other tests in this process rely on it
    assert jax.config.jax_enable_x64, f"{_label(page)} switched float64 off"


def commands(code: str) -> list[str]:
    """The commands of a shell block: ``$ `` prompts and comments dropped, continued lines
    joined, ``a && b`` split."""
    joined = re.sub(r"\s*\\\n\s*", " ", code)
    out = []
    for line in joined.splitlines():
        line = line.strip()
        line = line[2:] if line.startswith("$ ") else line
        if not line or line.startswith("#"):
            continue
        out += [part.strip() for part in line.split("&&")]
    return out


def check_command(command: str) -> None:
    """A ``jaxfsi`` command parses, and names what exists; a script it runs exists."""
    words = shlex.split(command, comments=True)
    words = words[:words.index(">")] if ">" in words else words  # a redirection is the shell's
    if not words:
        return
    if words[0] == "jaxfsi":
        try:
            args = cli.parser().parse_args(words[1:])
        except SystemExit as exc:
            raise AssertionError(f"{command!r} does not parse (exit {exc.code})") from None
        case = args.command == "run" and (args.scene or "").endswith(".toml")
        if args.command == "show" or (args.command == "run" and args.from_summary is None and not case):
            assert args.scene in scenes.REGISTRY, f"{command!r}: no scene {args.scene!r}"
        if args.command == "run" and args.from_summary is None and not case:
            cli.scene_kwargs(scenes.REGISTRY[args.scene], args.set)  # unknown option: SystemExit
        elif args.command == "calibrate":
            assert args.case in cases.CASES, f"{command!r}: no case {args.case!r}"
    elif words[0] in ("python", "python3", "bash") and len(words) > 1 and not words[1].startswith("-"):
        assert (ROOT / words[1]).is_file(), f"{command!r}: no file {words[1]}"


@pytest.mark.parametrize("page", _pages_with(SHELL))
def test_shell_commands_parse(page):
    for line, code in blocks(page, SHELL):
        for command in commands(code):
            try:
                check_command(command)
            except (AssertionError, SystemExit) as err:
                raise AssertionError(f"{_label(page)}:{line}: {err}") from None


def test_readme_starts_with_the_set_up_commands_and_stays_short():
    lines = README.read_text().splitlines()
    code = [line[4:] for line in lines if line.startswith("    ") and line.strip()]
    assert tuple(code[:2]) == SET_UP
    first_fence = next(k for k, line in enumerate(lines) if line.startswith("```"))
    assert lines.index("    " + SET_UP[1]) < first_fence  # the first two commands on the page
    for command in SET_UP:
        for part in commands(command):
            check_command(part)
    assert len(lines) <= 300, f"README.md has {len(lines)} lines (at most 300)"


@pytest.mark.parametrize("page", [pytest.param(page, id=_label(page)) for page in PAGES])
def test_figures_come_from_the_results_files(page):
    """No figure is typed into a page: images appear only in generated result blocks, and
    each links a file of ``benchmarks/results`` that exists."""
    text = page.read_text()
    outside = BLOCK.sub("", text)
    assert not IMAGE.search(outside), f"{_label(page)}: a figure outside a results block"
    for m in IMAGE.finditer(text):
        target = (page.parent / m.group("path")).resolve()
        assert target.parent == ROOT / "benchmarks" / "results" and target.is_file(), m.group(0)


def _nav_pages(nav):
    for entry in nav:
        value = next(iter(entry.values())) if isinstance(entry, dict) else entry
        if isinstance(value, list):
            yield from _nav_pages(value)
        else:
            yield value


def test_the_site_lists_every_page_and_documents_every_module():
    yaml = pytest.importorskip("yaml")
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    nav = set(_nav_pages(config["nav"]))
    pages = {page.relative_to(DOCS).as_posix() for page in DOCS.rglob("*.md")}
    assert nav == pages, f"not in the nav: {sorted(pages - nav)}; missing pages: {sorted(nav - pages)}"

    documented = set()
    for page in sorted((DOCS / "api").glob("*.md")):
        for name in re.findall(r"^::: ([\w.]+)", page.read_text(), re.M):
            assert importlib.util.find_spec(name) is not None, f"docs/api/{page.name}: no module {name}"
            documented.add(name)
    package = ROOT / "jaxfsi"
    modules = set()
    for path in package.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if any(part.startswith("_") and part != "__init__" for part in parts):
            continue
        modules.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    modules.discard("jaxfsi")  # the package's own namespace re-exports the modules' names
    assert modules <= documented, f"no API reference for {sorted(modules - documented)}"


def test_shell_command_check_catches_mistakes():
    """The command check can fail: a misspelt flag, an unknown scene, option or case."""
    for bad in ("jaxfsi run dam-break --dxx 0.1", "jaxfsi run no-such-scene",
                "jaxfsi run dam-break --set no_such_option=1", "jaxfsi calibrate no-such-case",
                "python benchmarks/no_such_script.py"):
        with pytest.raises((AssertionError, SystemExit)):
            check_command(bad)
    assert commands("$ jaxfsi list  # the scenes\n# a comment\njaxfsi run cantilever \\\n  --x64") == [
        "jaxfsi list  # the scenes", "jaxfsi run cantilever --x64"]

