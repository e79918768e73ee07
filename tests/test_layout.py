"""The package's shape, read from its source: the import graph has no cycle, the method
packages (sph/, nmm/) import nothing of the driver, scene, coupling or command line, no
module passes 500 lines, no function 60 (the scene functions of jaxfsi/scenes/ aside),
the composed step 40, and nothing outside the package imports a private name of it."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "jaxfsi"
#: what the method packages may not import: the layers above them
ABOVE = ("jaxfsi.driver", "jaxfsi.scene", "jaxfsi.step", "jaxfsi.summary", "jaxfsi.coupling", "jaxfsi.cli",
         "jaxfsi.scenes", "jaxfsi.calibrate", "jaxfsi.cases", "jaxfsi.plot")


def _modules():
    """name -> (path, parsed source) of every module of the package."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = (path, ast.parse(path.read_text()))
    return out


MODULES = _modules()


def _imports(name, tree):
    """The package's modules that module ``name`` imports (relative imports resolved)."""
    package = name if MODULES[name][0].name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return {m for m in found if m in MODULES and m != name}


GRAPH = {name: _imports(name, tree) for name, (_, tree) in MODULES.items()}


def test_the_import_graph_has_no_cycle():
    # package __init__ files re-export their own modules: edges from a package to its
    # submodules are not dependencies of the submodules on the package
    graph = {m: {d for d in deps if not d.startswith(m + ".")} for m, deps in GRAPH.items()}
    state, cycles = {}, []

    def visit(node, path):
        state[node] = "open"
        for dep in sorted(graph[node]):
            if state.get(dep) == "open":
                cycles.append(path[path.index(dep):] + [dep])
            elif dep not in state:
                visit(dep, path + [dep])
        state[node] = "done"

    for name in graph:
        if name not in state:
            visit(name, [name])
    assert not cycles, f"import cycles: {cycles}"


def test_the_method_packages_import_nothing_above_them():
    upward = {name: sorted(d for d in deps if d.startswith(ABOVE))
              for name, deps in GRAPH.items() if name.startswith(("jaxfsi.sph", "jaxfsi.nmm"))}
    assert not {n: d for n, d in upward.items() if d}


def _functions(tree):
    """Each function and the lines of its body (its docstring left out)."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                body = body[1:]
            yield node, (body[-1].end_lineno - body[0].lineno + 1) if body else 0


def test_modules_and_functions_stay_short():
    long_modules = {n: len(p.read_text().splitlines()) for n, (p, _) in MODULES.items()}
    assert not {n: k for n, k in long_modules.items() if k > 500}
    long_functions = {f"{n}.{f.name}": k for n, (_, tree) in MODULES.items()
                      if not n.startswith("jaxfsi.scenes") for f, k in _functions(tree) if k > 60}
    assert not long_functions
    step = next(k for f, k in _functions(MODULES["jaxfsi.step"][1]) if f.name == "step")
    assert step <= 40


def test_nothing_outside_the_package_imports_a_private_name():
    private = []
    for path in [*ROOT.glob("tests/**/*.py"), *ROOT.glob("benchmarks/**/*.py")]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("jaxfsi"):
                private += [f"{path.name}: {a.name}" for a in node.names if a.name.startswith("_")]
            if isinstance(node, ast.Import):
                private += [f"{path.name}: {a.name}" for a in node.names if a.name.startswith("jaxfsi")
                            and any(p.startswith("_") for p in a.name.split("."))]
    assert not private
