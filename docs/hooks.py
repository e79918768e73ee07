"""MkDocs hooks of the documentation site (``mkdocs.yml``: ``hooks``).

- The figures: pages link the PNGs of ``benchmarks/results`` where they lie in the
  repository (``../benchmarks/results/NAME.png`` from a page in ``docs/``), so the links
  work on GitHub as they stand; the site serves those same files under ``results/`` and
  the links are pointed there when a page is built. No copy lives in ``docs/`` to drift
  from the results.
- Docstrings: their reStructuredText roles (``:func:`calibrate```, ``:class:`~.topology.Topology```)
  are shown as the code they name, without the role; a bracketed unit right after
  another bracket, as in ``[x0, x1] x [y0, y1] [m]``, would be Markdown's ``[text] [label]``
  reference link, which the cross-reference plugin reports as a missing target: it is
  rendered as the text it is.
"""

import posixpath
import re
from pathlib import Path

import markdown
from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
SERVED = "results"  # the site's folder of the results' figures
# a link to a results figure, relative to the page that holds it
FIGURE = re.compile(r"\]\((?P<up>(?:\.\./)+)benchmarks/results/(?P<name>[\w.-]+\.png)\)")


class _UnitAfterBracket(markdown.inlinepatterns.InlineProcessor):
    """`` [unit]`` right after a ``]``: plain text, not the label of a reference link."""

    def handleMatch(self, m, data):
        return m.group(0), m.start(0), m.end(0)


class _Roles(markdown.preprocessors.Preprocessor):
    """``:func:`a.b```, ``:class:`~a.B``` -> ```a.b```, ```B```."""

    ROLE = re.compile(r":(?:func|class|meth|mod|attr|data|exc|obj):`(?P<tilde>~?)(?P<name>[^`]+)`")

    def run(self, lines):
        def code(m):
            name = m.group("name").rsplit(".", 1)[-1] if m.group("tilde") else m.group("name")
            return f"`{name}`"

        return [self.ROLE.sub(code, line) for line in lines]


class _Docstrings(markdown.Extension):
    def extendMarkdown(self, md):
        md.preprocessors.register(_Roles(md), "jaxfsi_roles", 35)
        # above the reference-link patterns (170) and the cross-reference plugin's (168)
        md.inlinePatterns.register(_UnitAfterBracket(r"(?<=\]) \[[^\[\]]+\]", md), "jaxfsi_units", 175)


@event_priority(100)  # before mkdocstrings reads the Markdown extensions
def on_config(config):
    config.markdown_extensions.append(_Docstrings())
    return config


def on_files(files, config):
    """Serve every figure of ``benchmarks/results`` at ``results/NAME.png``."""
    for png in sorted(RESULTS.glob("*.png")):
        files.append(File.generated(config, f"{SERVED}/{png.name}", abs_src_path=str(png)))
    return files


def on_page_markdown(markdown_text, page, config, files):
    """Point the page's links to results figures at the served copies, checking that a
    link climbs out of ``docs/`` exactly to the repository root."""
    depth = page.file.src_uri.count("/") + 1  # docs/<page>.md sits one level below the root

    def served(m):
        if len(m.group("up")) // 3 != depth:
            raise ValueError(f"{page.file.src_uri}: {m.group(0)[2:-1]} is not the repository's "
                             "benchmarks/results (python benchmarks/readme.py writes the right path)")
        target = f"{SERVED}/{m.group('name')}"
        return "](" + posixpath.relpath(target, posixpath.dirname(page.file.src_uri) or ".") + ")"

    return FIGURE.sub(served, markdown_text)
