"""Case files (``jaxfsi run case.toml``): a run described in TOML, checked before anything is
built, each mistake named with its key and line.

A case is either a built-in scene with its options::

    scene = "dam-break"
    t_end = 0.5                # [s], optional (the scene's own end)
    precision = "float64"      # optional (float32; a scene that needs float64 gets it)
    probes = ["p:P1=3.22,0.12"]  # optional, as --probe takes them
    [options]                  # any keyword of the scene function (jaxfsi show SCENE)
    dx = 0.02

or a fluid scene built from polygons (:func:`jaxfsi.make_scene`)::

    [fluid_scene]
    name = "my-tank"
    dx = 0.02                  # [m]
    lower = [-0.2, -0.2]       # the domain [m]
    upper = [1.2, 1.2]
    v_ref = 2.0                # the largest flow speed expected [m/s]
    t_end = 1.0                # [s]
    fluid = [[[0, 0], [0.4, 0], [0.4, 0.3], [0, 0.3]]]   # polygons [m]
    walls = [[[0, 1], [0, 0], [1, 0], [1, 1]]]            # polylines [m], the fluid on their left
    [fluid_scene.params]       # jaxfsi.Params keywords
    c0 = 20.0

with, optionally, a solid body coupled to it (:func:`jaxfsi.make_solid_scene`)::

    [fluid_scene.solid]
    body = [[0.5, 0], [0.52, 0], [0.52, 0.1], [0.5, 0.1]]   # a polygon [m]
    mesh_size = 0.005          # the cover's cells [m]; mesh lines through the body's lower-left corner
    fixed = [[[0.5, 0], [0.52, 0]]]                        # segments [m] on mesh lines, clamped
    wetted = [[[0.5, 0], [0.5, 0.1], [0.52, 0.1], [0.52, 0]]]  # polylines [m], the fluid on their left
    [fluid_scene.solid.material]   # jaxfsi.Material keywords: E, nu, rho (damping, gravity)
    E = 1e6
    nu = 0.3
    rho = 1100.0
    [[fluid_scene.solid.loads]]    # a uniform traction [Pa] along a segment of the body
    from = [0.5, 0.1]
    to = [0.52, 0.1]
    traction = [0.0, -100.0]

:func:`case_text` writes a built-in scene's own case file (``jaxfsi show SCENE --case``).
"""

import inspect
import re
from pathlib import Path

import numpy as np
import tomllib

TOP = {"scene", "t_end", "n_steps", "precision", "options", "probes", "fluid_scene"}
FLUID_SCENE = {"name", "dx", "lower", "upper", "v_ref", "t_end", "fluid", "walls", "params", "dt",
               "save_every", "solid"}
REQUIRED = ("name", "dx", "lower", "upper", "v_ref", "t_end", "fluid")
PARAMS = ("rho0", "c0", "alpha", "nu", "delta", "gravity")
#: the solid table's keys, with their defaults (None: required)
SOLID = {"name": "solid", "body": None, "mesh_size": None, "fixed": None, "wetted": None, "material": None,
         "loads": [], "order": 1, "plane": "strain", "kinematics": "linear", "newmark_gamma": 0.6,
         "newton_iterations": 1, "load_relaxation": 1.0}
MATERIAL = {"E", "nu", "rho", "damping", "gravity"}
#: a load's keys and their units
LOAD = {"from": "[m]", "to": "[m]", "traction": "[Pa]"}


class CaseError(ValueError):
    """A case file that cannot be run: the message names the key and its line."""


class Case:
    """A case file read and checked: the built-in ``scene`` and its ``options`` (or a
    ``fluid_scene`` table), the end (``t_end`` [s] or ``n_steps``), the ``precision`` and
    the ``probes`` (``KIND:NAME=x,y``)."""

    def __init__(self, path):
        self.path = Path(path)
        self.text = self.path.read_text()
        try:
            data = tomllib.loads(self.text)
        except tomllib.TOMLDecodeError as err:
            raise CaseError(f"{self.path}: not TOML: {err}") from None
        self.data = data
        for key in data:
            if key not in TOP:
                self.fail(key, f"unknown key (the keys are: {', '.join(sorted(TOP))})")
        if ("scene" in data) == ("fluid_scene" in data):
            raise CaseError(f"{self.path}: give either scene = \"NAME\" or a [fluid_scene] table")
        self.scene = self.typed("scene", str) if "scene" in data else None
        self.options = self.typed("options", dict, {})
        self.t_end = self.number("t_end", data, positive=True)
        self.n_steps = self.typed("n_steps", int)
        self.precision = self.typed("precision", str, "float32")
        if self.precision not in ("float32", "float64"):
            self.fail("precision", f"must be \"float32\" or \"float64\", got {self.precision!r}")
        self.probes = self.typed("probes", list, [])
        for probe in self.probes:
            if not isinstance(probe, str):
                self.fail("probes", f"each probe is a string KIND:NAME=x,y, got {probe!r}")
        self.fluid_scene = self._fluid_scene() if "fluid_scene" in data else None

    def line(self, name) -> int | None:
        """The line (1-based) where the dotted ``name`` is set (``table.key`` in its
        table) or, a table, where it opens."""
        lines = self.text.splitlines()
        table, _, key = name.rpartition(".")
        header = re.compile(r"\s*\[+\s*([\w.]+)\s*\]+")
        current = ""
        for k, text in enumerate(lines, start=1):
            opened = header.match(text)
            if opened:
                current = opened.group(1)
                if current == name:
                    return k
            elif current == table and re.match(rf"\s*{re.escape(key)}\s*=", text):
                return k
        return None

    def fail(self, name, message):
        line = self.line(name)
        where = f"line {line}: " if line else ""
        raise CaseError(f"{self.path}: {where}{name}: {message}")

    def typed(self, key, kind, default=None, table=None):
        value = (self.data if table is None else table[1]).get(key, default)
        name = key if table is None else f"{table[0]}.{key}"
        if value is not None and not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
            self.fail(name, f"must be {kind.__name__}, got {type(value).__name__} {value!r}")
        return value

    def number(self, key, table, positive=False, name=None):
        value = table.get(key)
        name = name or key
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(name, f"must be a number, got {type(value).__name__} {value!r}")
        if positive and not value > 0:
            self.fail(name, f"must be positive, got {value}")
        return float(value)

    def points(self, name, value, closed):
        """A polygon or polyline (n, 2) [m], checked (a polygon: not self-intersecting)."""
        try:
            x = np.asarray(value, np.float64)
        except (ValueError, TypeError):
            x = None
        if x is None or x.ndim != 2 or x.shape[1] != 2 or len(x) < (3 if closed else 2):
            self.fail(name, f"must be a list of [x, y] points ({3 if closed else 2} at the least)")
        if closed and _self_intersecting(x):
            self.fail(name, "the polygon intersects itself")
        return x

    def _fluid_scene(self):
        table = self.typed("fluid_scene", dict)
        for key in table:
            if key not in FLUID_SCENE:
                self.fail(f"fluid_scene.{key}", f"unknown key (the keys are: "
                                                f"{', '.join(sorted(FLUID_SCENE))})")
        for key in REQUIRED:
            if key not in table:
                self.fail("fluid_scene", f"{key} is missing (needed: {', '.join(REQUIRED)})")
        out = {"name": self.typed("name", str, table=("fluid_scene", table))}
        for key in ("dx", "v_ref", "t_end", "dt"):
            out[key] = self.number(key, table, positive=True, name=f"fluid_scene.{key}")
        for key in ("lower", "upper"):
            out[key] = self.vector(f"fluid_scene.{key}", table[key], "[m]")
        where = ("fluid_scene", table)
        out["fluid"] = [self.points("fluid_scene.fluid", p, True)
                        for p in self.typed("fluid", list, table=where)]
        out["walls"] = [self.points("fluid_scene.walls", p, False)
                        for p in self.typed("walls", list, [], table=where)]
        params = self.typed("params", dict, {}, table=("fluid_scene", table))
        for key in params:
            if key not in PARAMS:
                self.fail(f"fluid_scene.params.{key}", f"unknown parameter (they are: {', '.join(PARAMS)})")
        out["params"] = params
        out["save_every"] = self.typed("save_every", int, table=("fluid_scene", table))
        out["solid"] = self._solid(table["solid"]) if "solid" in table else None
        return out

    def vector(self, name, value, unit):
        """A pair of numbers ``[x, y]`` in ``unit``, checked."""
        numbers = isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                  for v in value)
        if not (numbers and len(value) == 2):
            self.fail(name, f"must be [x, y] {unit}, got {value!r}")
        return tuple(float(v) for v in value)

    def _solid(self, table):
        """The ``[fluid_scene.solid]`` table checked: its keys, body, supports, wetted
        polylines, material and loads."""
        name = "fluid_scene.solid"
        if not isinstance(table, dict):
            self.fail(name, f"must be a table, got {type(table).__name__}")
        for key in table:
            if key not in SOLID:
                self.fail(f"{name}.{key}", f"unknown key (the keys are: {', '.join(sorted(SOLID))})")
        missing = [key for key, default in SOLID.items() if default is None and key not in table]
        if missing:
            self.fail(name, f"{missing[0]} is missing (needed: "
                            f"{', '.join(k for k, v in SOLID.items() if v is None)})")
        out = {key: table.get(key, default) for key, default in SOLID.items()}
        where = (name, table)
        for key in ("name", "plane", "kinematics"):
            self.typed(key, str, table=where)
        for key in ("order", "newton_iterations"):
            self.typed(key, int, table=where)
        for key in ("mesh_size", "newmark_gamma", "load_relaxation"):
            value = self.number(key, table, positive=True, name=f"{name}.{key}")
            out[key] = SOLID[key] if value is None else value
        out["body"] = self.points(f"{name}.body", table["body"], True)
        for key in ("fixed", "wetted"):
            lines = self.typed(key, list, table=where)
            out[key] = [self.points(f"{name}.{key}", line, False) for line in lines]
        material = self.typed("material", dict, table=where)
        for key in material:
            if key not in MATERIAL:
                self.fail(f"{name}.material.{key}", f"unknown key (they are: {', '.join(sorted(MATERIAL))})")
        out["material"] = {k: tuple(v) if isinstance(v, list) else v for k, v in material.items()}
        loads = self.typed("loads", list, [], table=where)
        out["loads"] = []
        for load in loads:
            if not isinstance(load, dict) or set(load) != set(LOAD):
                self.fail(f"{name}.loads", f"each load is a table of {', '.join(sorted(LOAD))}, got {load!r}")
            out["loads"].append({key: self.vector(f"{name}.loads.{key}", load[key], unit)
                                 for key, unit in LOAD.items()})
        return out

    def build(self):
        """The case's scene (its probes added)."""
        from .. import probes, scenes
        from ..params import Params
        from ..scene import make_scene

        if self.scene is not None:
            if self.scene not in scenes.REGISTRY:
                self.fail("scene", f"unknown scene {self.scene!r} (the scenes are: "
                                   f"{', '.join(scenes.REGISTRY)})")
            function = scenes.REGISTRY[self.scene]
            known = inspect.signature(function).parameters
            for key in self.options:
                if key not in known:
                    self.fail(f"options.{key}", f"not an option of {self.scene} (jaxfsi show {self.scene})")
            try:
                scene = function(**self.options)
            except (TypeError, ValueError) as err:
                raise CaseError(f"{self.path}: {self.scene}: {err}") from err
        else:
            f = self.fluid_scene
            try:
                params = Params(**{k: tuple(v) if isinstance(v, list) else v for k, v in f["params"].items()})
                coupled = {} if f["solid"] is None else _coupled(f["solid"])
                scene = make_scene(f["name"], dx=f["dx"], fluid=f["fluid"], walls=f["walls"],
                                   lower=f["lower"], upper=f["upper"], v_ref=f["v_ref"], t_end=f["t_end"],
                                   params=params, dt=f["dt"], save_every=f["save_every"], **coupled)
            except (TypeError, ValueError) as err:
                raise CaseError(f"{self.path}: fluid_scene: {err}") from err
        try:
            return probes.added(scene, self.probes) if self.probes else scene
        except ValueError as err:
            raise CaseError(f"{self.path}: probes: {err}") from None


def _coupled(solid: dict) -> dict:
    """:func:`jaxfsi.make_scene`'s ``solid``, ``wetted`` and ``interface`` from a checked
    solid table: the body on a structured cover whose mesh lines pass through its
    lower-left corner, clamped on the ``fixed`` segments, dissipative Newmark."""
    from ..nmm import cover as nmm_cover
    from ..nmm import dynamics
    from ..nmm import scene as nmm_scene
    from ..nmm.elastic import Material
    from ..nmm.model import SolidModel
    from ..options import InterfaceOptions
    from ..scene import make_solid_scene

    body = solid["body"]
    lower, upper = body.min(axis=0), body.max(axis=0)
    mesh = nmm_cover.structured_mesh(lower, upper, solid["mesh_size"], origin=lower)
    cover = nmm_cover.build_cover(mesh, body)
    model = SolidModel(order=solid["order"], plane=solid["plane"], kinematics=solid["kinematics"])
    fixed = np.zeros((cover.n_patches, model.dofs_per_patch), bool)
    for a, b in solid["fixed"]:
        on = nmm_scene.patches_on(cover, a, b)
        if not on.any():
            raise ValueError(f"the support {a.tolist()}-{b.tolist()} holds no patch: put it on a mesh line "
                             f"(the cover's lines pass through {lower.tolist()} every mesh_size)")
        fixed[on] = True
    loads = [nmm_scene.edge_load(cover, load["from"], load["to"], _uniform(load["traction"]))
             for load in solid["loads"]]
    scene = make_solid_scene(solid["name"], cover=cover, model=model, material=Material(**solid["material"]),
                             fixed=fixed, loads=loads, scheme=dynamics.dissipative(solid["newmark_gamma"]),
                             options=dynamics.SolverOptions(newton_iterations=solid["newton_iterations"]))
    return {"solid": scene, "wetted": solid["wetted"],
            "interface": InterfaceOptions(load_relaxation=solid["load_relaxation"])}


def _uniform(traction):
    """The traction function of :func:`jaxfsi.nmm.scene.edge_load`: ``traction`` (2,) [Pa]
    everywhere along the segment."""
    return lambda s: np.tile(np.asarray(traction, np.float64), (len(s), 1))


def _self_intersecting(x) -> bool:
    """Whether two edges of the closed polygon x (n, 2) that share no vertex cross."""
    n = len(x)
    edges = [(x[i], x[(i + 1) % n]) for i in range(n)]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue
            (p, q), (r, s) = edges[i], edges[j]
            if cross(p, q, r) * cross(p, q, s) < 0 and cross(r, s, p) * cross(r, s, q) < 0:
                return True
    return False


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace('\\', '\\\\').replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def case_text(name: str) -> str:
    """The case file of built-in scene ``name`` with every option at its default (those
    computed from the others, where None, left as comments)."""
    from .. import scenes
    from ..docstrings import option_units, summary_line

    function = scenes.REGISTRY[name]
    units = option_units(function)
    lines = [f"# {name}: {summary_line(function)}", "# jaxfsi run THIS.toml; jaxfsi show " + name,
             f'scene = "{name}"', "", "[options]"]
    for option, parameter in inspect.signature(function).parameters.items():
        unit = f"  # [{units[option]}]" if option in units else ""
        if parameter.default is None:
            lines.append(f"# {option} =   (computed from the others){unit}")
        elif isinstance(parameter.default, (bool, int, float, str, list, tuple)):
            lines.append(f"{option} = {_toml(parameter.default)}{unit}")
    return "\n".join(lines) + "\n"
