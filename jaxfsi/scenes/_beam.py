"""What the beam scenes share: a rectangular body clamped at x = 0 on a cover that may
or may not follow its edges, and the period of a recorded oscillation."""

import numpy as np

from .. import reference
from ..nmm import cover as nmm_cover
from ..nmm import elastic
from ..nmm import scene as nmm_scene
from ..scene import rectangle


def clamped_beam(length, height, mesh_size, conforming, model: elastic.SolidModel, corner=(0.0, 0.0)):
    """Cover of the beam [0, length] x [0, height] (shifted to start at ``corner``) and the
    mask of the DOFs clamped at its left end x = corner[0].

    The clamp needs the mesh line x = 0 (only the patches of nodes on it have weight
    there); a non-conforming cover (``conforming=False``) is shifted by 0.37 of a cell in y
    and stretched so that no mesh line meets the top, bottom or free end.
    """
    if not (length > 0 and height > 0 and mesh_size > 0):
        raise ValueError(f"length, height and mesh_size must be positive, got {length}, {height}, "
                         f"{mesh_size}")
    x0, y0 = corner
    if conforming:
        size, origin = mesh_size, (x0, y0)
    else:
        size = length / (round(length / mesh_size) + 0.5)
        origin = (x0, y0 - 0.37 * size)
    mesh = nmm_cover.structured_mesh((x0, y0), (x0 + length, y0 + height), size, origin=origin)
    cover = nmm_cover.build_cover(mesh, rectangle(x0, y0, x0 + length, y0 + height))
    fixed = np.zeros((cover.n_patches, model.dofs_per_patch), bool)
    fixed[nmm_scene.patches_on(cover, (x0, y0 - size), (x0, y0 + height + size))] = True
    return cover, fixed


def period(t, signal):
    """Mean period [s] of ``signal`` over the whole record (:func:`reference.oscillation`);
    NaN with fewer than three crossings of its mean."""
    return 1.0 / reference.oscillation(t, signal, (t[0], t[-1]))[2]


def energy_drift(energy):
    """max |E(t) - E(0)| / |E(0)| over the run."""
    e = np.asarray(energy)
    return float(np.max(np.abs(e - e[0])) / abs(e[0]))


def tip_series(records, name="tip"):
    return {"t": records["t"].tolist(), "ux": records[name][:, 0].tolist(),
            "uy": records[name][:, 1].tolist()}
