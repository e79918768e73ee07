"""A scene function's docstring as the command line and case files show it: without its
reStructuredText markup, its first paragraph, each keyword's unit."""

import inspect
import re


def plain(text: str) -> str:
    """Docstring text without its reStructuredText markup (``code``, :role:`target`)."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", lambda m: m.group(1).rsplit(".", 1)[-1], text)
    return re.sub(r"``([^`]+)``", r"\1", text)


def summary_line(function) -> str:
    """The first paragraph of a function's docstring (whole sentences), on one line, plain."""
    return plain(" ".join(inspect.getdoc(function).split("\n\n")[0].split()))


def option_units(function) -> dict:
    """Each keyword's unit where its docstring gives one: ``NAME [unit]``, ``A x B [unit]``
    (both) or ``NAME thick [unit]`` (one adjective between)."""
    doc = plain(inspect.getdoc(function))
    units = {}
    for name in inspect.signature(function).parameters:
        pattern = (rf"\b{re.escape(name)}\b(?:\s+x\s+\w+)*(?:\s+(?:thick|deep|high|wide|long|apart))?"
                   rf"\s*\[([^\]]+)\]")
        pattern_after = rf"\b\w+\s+x\s+{re.escape(name)}\b\s*\[([^\]]+)\]"
        match = re.search(pattern, doc) or re.search(pattern_after, doc)
        if match:
            units[name] = match.group(1)
    return units
