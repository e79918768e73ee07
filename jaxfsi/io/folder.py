"""A run's folder, written as the run goes (``simulate(..., out=OUT)``, ``jaxfsi run``):
``frames/NNNNN.npz``, one a saved frame (:func:`jaxfsi.fields.frame`), ``records/NNNNN.npz``,
one a chunk (every per-step record by name), and ``summary.json`` (strict JSON) at the end
or at a stop. A run stopped or killed keeps every frame and record up to its last chunk;
:func:`load` gives them back as arrays."""

import json
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import fields
from ..scene import Scene

FRAMES, RECORDS, SUMMARY, GEOMETRY = "frames", "records", "summary.json", "geometry.npz"


def _replace(path: Path, write) -> None:
    """Write through a temporary file and rename it: a reader never sees half a file."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        write(f)
    os.replace(tmp, path)


def _numbered(folder: Path) -> list[Path]:
    return sorted(folder.glob("[0-9]*.npz"))


class Writer:
    """Writes a run into ``out`` (created; frames and records of an earlier run there are
    removed first, so that the folder holds one run; ``kept``: resuming, the counts of
    frames and records to keep, those after them removed); ``vtk``: each frame's
    ParaView files too (:mod:`jaxfsi.io.vtk`)."""

    def __init__(self, out, scene: Scene, params, vtk: bool = False, kept: tuple[int, int] = (0, 0)):
        self.out, self.scene, self.params = Path(out), scene, params
        for name, keep in zip((FRAMES, RECORDS), kept):
            folder = self.out / name
            folder.mkdir(parents=True, exist_ok=True)
            for old in _numbered(folder)[keep:]:
                old.unlink()
        (self.out / SUMMARY).unlink(missing_ok=True)
        self.mesh = fields.Mesh(scene) if scene.solid is not None else None
        n_rigid = fields.boundary_counts(scene)[0]
        geometry = {"n_rigid": np.asarray(n_rigid)}
        if n_rigid:
            geometry["rigid_x"] = np.asarray(scene.fluid.wall.x[:n_rigid])
        if self.mesh is not None:
            geometry.update({"solid_vertices": self.mesh.vertices, "solid_counts": self.mesh.counts})
        _replace(self.out / GEOMETRY, lambda f: np.savez(f, **geometry))
        self.n_frames, self.n_records = kept
        self.series = None
        if vtk:
            from . import vtk as vtk_files

            self.series = vtk_files.Series(self.out, scene, self.mesh, kept=kept[0])

    def frame(self, state) -> None:
        """Append the frame of ``state``."""
        data = fields.frame(self.scene, self.params, state, self.mesh)
        _replace(self.out / FRAMES / f"{self.n_frames:05d}.npz", lambda f: np.savez(f, **data))
        self.n_frames += 1
        if self.series is not None:
            self.series.frame(data)

    def records(self, by_name: dict) -> None:
        """Append one chunk's records (arrays by name, a row a step)."""
        _replace(self.out / RECORDS / f"{self.n_records:05d}.npz", lambda f: np.savez(f, **by_name))
        self.n_records += 1

    def summary(self, summary: dict) -> None:
        """Write ``summary.json`` (strict JSON: no NaN or Infinity)."""
        text = json.dumps(summary, indent=2, allow_nan=False).encode()
        _replace(self.out / SUMMARY, lambda f: f.write(text))


class Run(NamedTuple):
    """A run read back (:func:`load`): its ``summary`` (None if the run was killed before
    writing it), ``records`` (arrays by name, a row a step), ``frames`` (arrays by name,
    a row a frame: ``frames["t"]``, ``frames["fluid_x"]`` (n_frames, n_fluid, 2), ...) and
    ``geometry``: what does not change (``n_rigid``, the boundary rows of rigid walls, and
    ``rigid_x``, their positions [m]; a solid's ``solid_vertices`` (V, 2) [m] and
    ``solid_counts``, the vertices of each of its manifold elements, in order)."""

    summary: dict | None
    records: dict
    frames: dict
    geometry: dict


def _stacked(files: list[Path], join) -> dict:
    loaded = [np.load(f) for f in files]
    if not loaded:
        return {}
    return {name: join([d[name] for d in loaded]) for name in loaded[0].files}


def load(out) -> Run:
    """The run written to ``out`` (by ``jaxfsi run`` or ``simulate(..., out=...)``)."""
    out = Path(out)
    if not (out / FRAMES).is_dir():
        raise FileNotFoundError(f"{out} holds no run (no {FRAMES}/ folder)")
    summary = json.loads((out / SUMMARY).read_text()) if (out / SUMMARY).exists() else None
    geometry = dict(np.load(out / GEOMETRY)) if (out / GEOMETRY).exists() else {}
    return Run(summary, _stacked(_numbered(out / RECORDS), np.concatenate),
               _stacked(_numbered(out / FRAMES), np.stack), geometry)
