"""ParaView files of a run (``jaxfsi run --vtk``): each saved frame as VTK XML unstructured
grids written through meshio, and ``run.pvd``, the series ParaView opens with its times.

Per frame k, in ``vtk/``: ``fluid_k.vtu`` (the fluid particles as vertices: velocity,
pressure, density, active), ``boundary_k.vtu`` (the boundary particles: velocity and
``virtual`` = 1 for a coupled solid's virtual particles, 0 for rigid walls),
``solid_k.vtu`` (the manifold elements as polygons at their displaced vertices:
displacement on the vertices; sigma_xx, sigma_yy, sigma_xy and von Mises on the elements)
and, cracking, ``crack_k.vtu`` (the quadrature points in use with their stress, and the
crack's segments as lines)."""

import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from .. import fields

FOLDER, SERIES = "vtk", "run.pvd"
STRESS = ("sigma_xx", "sigma_yy", "sigma_xy")
PARTS = ("fluid", "boundary", "solid", "crack")


def _points(x):
    x = np.asarray(x, np.float64)
    return np.column_stack([x, np.zeros(len(x))])  # VTK points are 3D


def _vertices(n):
    return [("vertex", np.arange(n).reshape(-1, 1))]


def _polygons(counts):
    """Cell blocks of the elements (one block a vertex count, in element order within
    it) and the element index of each cell, block after block."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    blocks, order = [], []
    for n in np.unique(counts):
        which = np.nonzero(counts == n)[0]
        blocks.append(("polygon" if n > 4 else {3: "triangle", 4: "quad"}[int(n)],
                       starts[which, None] + np.arange(n)[None, :]))
        order.append(which)
    return blocks, np.concatenate(order)


def meshes(scene, frame: dict, mesh: fields.Mesh | None) -> dict:
    """The frame's meshio meshes by part name ("fluid", "boundary", "solid", "crack")."""
    out = {}
    if "fluid_x" in frame:
        p = frame["fluid_p"]
        out["fluid"] = meshio.Mesh(_points(frame["fluid_x"]), _vertices(len(p)), point_data={
            "velocity": _points(frame["fluid_v"]), "pressure": p, "density": frame["fluid_rho"],
            "active": frame["fluid_active"].astype(np.uint8)})
    if "wall_x" in frame:
        rigid, virtual = fields.boundary_counts(scene)
        kind = np.concatenate([np.zeros(rigid, np.uint8), np.ones(virtual, np.uint8)])
        out["boundary"] = meshio.Mesh(_points(frame["wall_x"]), _vertices(len(kind)), point_data={
            "velocity": _points(frame["wall_v"]), "virtual": kind})
    if "solid_stress" in frame:
        blocks, order = _polygons(mesh.counts)
        s, vm = frame["solid_stress"][order], frame["solid_von_mises"][order]
        cell_data = {name: [] for name in (*STRESS, "von_mises")}
        at = 0
        for _, cells in blocks:
            rows = slice(at, at + len(cells))
            for k, name in enumerate(STRESS):
                cell_data[name].append(s[rows, k])
            cell_data["von_mises"].append(vm[rows])
            at += len(cells)
        u = frame["solid_node_u"]
        out["solid"] = meshio.Mesh(_points(mesh.vertices + u), blocks, cell_data=cell_data,
                                   point_data={"displacement": _points(u)})
    if "crack_points_x" in frame:
        used = frame["crack_points_used"]
        x, s = frame["crack_points_x"][used], frame["crack_points_stress"][used]
        segments = frame["crack_segments"][frame["crack_owner"] >= 0].reshape(-1, 2)
        points = np.concatenate([x, segments])
        lines = len(x) + np.arange(len(segments)).reshape(-1, 2)
        stress = np.concatenate([s, np.zeros((len(segments), 3))])
        cells = [("vertex", np.arange(len(x)).reshape(-1, 1)), ("line", lines)]
        out["crack"] = meshio.Mesh(_points(points), cells,
                                   point_data={name: stress[:, k] for k, name in enumerate(STRESS)})
    return out


class Series:
    """Writes each frame's files as it comes and keeps ``run.pvd`` current (``kept``:
    resuming, the frames of the series to keep, those after them removed)."""

    def __init__(self, out, scene, mesh, kept: int = 0):
        self.folder, self.scene, self.mesh = Path(out) / FOLDER, scene, mesh
        self.folder.mkdir(parents=True, exist_ok=True)
        self.entries = []
        if kept and (self.folder.parent / SERIES).exists():
            root = ET.parse(self.folder.parent / SERIES).getroot()
            rows = [(float(d.get("timestep")), d.get("name"), Path(d.get("file")).name)
                    for d in root.iter("DataSet")]
            self.entries = [row for row in rows if int(row[2].rsplit("_", 1)[1].split(".")[0]) < kept]
        keep = {name for _, _, name in self.entries}
        for old in self.folder.glob("*.vtu"):
            if old.name not in keep:
                old.unlink()

    def frame(self, frame: dict) -> None:
        k = len({t for t, _, _ in self.entries})
        for part, m in meshes(self.scene, frame, self.mesh).items():
            name = f"{part}_{k:05d}.vtu"
            meshio.write(self.folder / name, m, file_format="vtu")
            self.entries.append((float(frame["t"]), part, name))
        self._series()

    def _series(self):
        parts = sorted({part for _, part, _ in self.entries}, key=PARTS.index)
        rows = [f'    <DataSet timestep="{t!r}" part="{parts.index(part)}" name={quoteattr(part)} '
                f'file={quoteattr(f"{FOLDER}/{name}")}/>' for t, part, name in self.entries]
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                + "\n".join(rows) + "\n  </Collection>\n</VTKFile>\n")
        tmp = self.folder.parent / (SERIES + ".tmp")
        tmp.write_text(text)
        tmp.replace(self.folder.parent / SERIES)
