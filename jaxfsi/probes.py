"""Gauges placed anywhere, recorded every step: the fluid's pressure (``p``, eq. 9 with the
hydrostatic correction, as the scenes' wall sensors), velocity (``v``) and density
(``rho``) at a point, and the solid's displacement (``u``) and Cauchy stress (``s``: xx,
yy, xy) at a point of the body. Given
as ``KIND:NAME=x,y`` (``jaxfsi run --probe``, a case file's ``probes``) or as
:class:`Probe`; written as ``probes.csv`` and shown in ``probes.png``."""

import dataclasses
import re
from typing import NamedTuple

import jax
import numpy as np

from .nmm import elastic
from .nmm.topology import relocate
from .scene import Scene
from .sph.observers import FieldProbe, PressureProbe

#: kind -> (what it records, unit, the part it reads)
KINDS = {"p": ("pressure", "Pa", "fluid"), "v": ("velocity", "m/s", "fluid"),
         "rho": ("density", "kg/m^3", "fluid"), "u": ("displacement", "m", "solid"),
         "s": ("stress", "Pa", "solid")}

#: a record's components, by its width
COMPONENTS = {2: ("x", "y"), 3: ("xx", "yy", "xy")}


class Probe(NamedTuple):
    """A gauge: its ``kind`` (:data:`KINDS`), ``name`` (its record's) and ``point`` (x, y) [m]."""

    kind: str
    name: str
    point: tuple[float, float]


def parse(text: str) -> Probe:
    """A probe from ``KIND:NAME=x,y`` (``p:gauge=1.2,0.05``)."""
    match = re.fullmatch(r"\s*(\w+)\s*:\s*([A-Za-z_]\w*)\s*=\s*([^,]+),([^,]+)\s*", text)
    if match is None:
        raise ValueError(f"a probe is KIND:NAME=x,y (KIND one of {', '.join(KINDS)}), got {text!r}")
    kind, name, x, y = match.groups()
    try:
        point = (float(x), float(y))
    except ValueError:
        raise ValueError(f"probe {name!r}: its point must be two numbers, got {x!r}, {y!r}") from None
    return checked(Probe(kind, name, point))


def checked(probe: Probe) -> Probe:
    """The probe, its kind and point checked."""
    if probe.kind not in KINDS:
        raise ValueError(f"probe {probe.name!r}: kind {probe.kind!r} is not one of {', '.join(KINDS)}")
    if not all(np.isfinite(probe.point)) or len(probe.point) != 2:
        raise ValueError(f"probe {probe.name!r}: its point must be two finite numbers, got {probe.point}")
    return Probe(probe.kind, probe.name, (float(probe.point[0]), float(probe.point[1])))


def added(scene: Scene, probes) -> Scene:
    """``scene`` with the ``probes`` (:class:`Probe` or ``KIND:NAME=x,y``) recorded every
    step: fluid probes as observers (a point outside the domain refused), solid probes
    as points of the body (a point outside it refused)."""
    probes = [parse(p) if isinstance(p, str) else checked(Probe(*p)) for p in probes]
    taken = set(_record_names(scene))
    for probe in probes:
        part = KINDS[probe.kind][2]
        if getattr(scene, part) is None:
            raise ValueError(f"probe {probe.name!r} ({probe.kind}) reads the {part}; "
                             f"scene {scene.name!r} has none")
        names = {probe.name, f"{probe.name}_stress"} if part == "solid" else {probe.name}
        if names & taken:
            raise ValueError(f"probe name {probe.name!r} is taken (by a record of the scene or "
                             "another probe)")
        taken |= names
    fluid = [p for p in probes if KINDS[p.kind][2] == "fluid"]
    solid = [p for p in probes if KINDS[p.kind][2] == "solid"]
    if fluid:
        S = scene.fluid.structure
        observers = [(p.name, PressureProbe((p.point,)) if p.kind == "p" else FieldProbe((p.point,), p.kind))
                     for p in fluid]
        for _, observer in observers:
            observer.check(S.lower, S.upper)
        scene = scene.with_fluid_structure(observers=S.observers + tuple(observers))
    if solid:
        body = scene.solid
        points = elastic.probe(body.cover, np.array([p.point for p in solid]))
        if body.fracture is not None:
            points = relocate(body.fracture.topology, points)
        merged = jax.tree.map(lambda a, b: np.concatenate([np.asarray(a), np.asarray(b)]), body.probes,
                              points)
        names = body.structure.probe_names + tuple(p.name for p in solid)
        structure = dataclasses.replace(body.structure, probe_names=names)
        body = dataclasses.replace(body, probes=merged, structure=structure)
        scene = dataclasses.replace(scene, solid=body)
    return dataclasses.replace(scene, info=scene.info + (("probes", tuple(probes)),))


def record_name(probe: Probe) -> str:
    """The name of the probe's record in :func:`jaxfsi.summary.records_by_name`: a solid
    probe records its point's displacement as NAME and its stress as NAME_stress."""
    return f"{probe.name}_stress" if probe.kind == "s" else probe.name


def _record_names(scene: Scene):
    names = ["t"]
    if scene.fluid is not None:
        names += [name for name, _ in scene.fluid.structure.observers]
    if scene.solid is not None:
        names += [n + suffix for n in scene.solid.structure.probe_names for suffix in ("", "_stress")]
    return names


def table(scene: Scene, records: dict) -> tuple[list[str], np.ndarray]:
    """The scene's probes' records as CSV columns: ``(header, rows)``, t [s] first, then
    a column per probe (``_x`` and ``_y`` for a vector, ``_xx``, ``_yy``, ``_xy`` for a
    stress), units in the header."""
    header, columns = ["t_s"], [np.asarray(records["t"])]
    for probe in scene.get("probes", ()):
        what, unit, _ = KINDS[probe.kind]
        value = np.asarray(records[record_name(probe)]).reshape(len(columns[0]), -1)
        if value.shape[1] == 1:
            header.append(f"{probe.name}_{what}_{unit}")
        else:
            header += [f"{probe.name}_{what}_{c}_{unit}" for c in COMPONENTS[value.shape[1]]]
        columns += list(value.T)
    return header, np.stack(columns, axis=1)


def write(scene: Scene, records: dict, out) -> list[str]:
    """``probes.csv`` and ``probes.png`` in ``out`` (nothing without probes); their names."""
    if not scene.get("probes"):
        return []
    from pathlib import Path

    from . import plot

    header, rows = table(scene, records)
    np.savetxt(Path(out) / "probes.csv", rows, delimiter=",", header=",".join(header), comments="")
    plot.panels(rows[:, 0], rows[:, 1:].T, header[1:], Path(out) / "probes.png")
    return ["probes.csv", "probes.png"]


def text(probe: Probe) -> str:
    """The probe as ``KIND:NAME=x,y`` (what :func:`parse` reads)."""
    return f"{probe.kind}:{probe.name}={probe.point[0]!r},{probe.point[1]!r}"
