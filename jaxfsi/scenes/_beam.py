"""What the beam scenes share: a rectangular body clamped at x = 0 on a cover that may
or may not follow its edges, and the period of a recorded oscillation."""

import numpy as np

from ..nmm import cover as nmm_cover
from ..nmm import elastic
from ..scene import rectangle


def clamped_beam(length, height, mesh_size, conforming, model: elastic.SolidModel):
    """Cover of the beam [0, length] x [0, height] and the mask of the DOFs clamped at x = 0.

    The clamp needs the mesh line x = 0 (only the patches of nodes on it have weight
    there); a non-conforming cover (``conforming=False``) is shifted by 0.37 of a cell in y
    and stretched so that no mesh line meets the top, bottom or free end.
    """
    if not (length > 0 and height > 0 and mesh_size > 0):
        raise ValueError(f"length, height and mesh_size must be positive, got {length}, {height}, "
                         f"{mesh_size}")
    if conforming:
        size, origin = mesh_size, (0.0, 0.0)
    else:
        size = length / (round(length / mesh_size) + 0.5)
        origin = (0.0, -0.37 * size)
    mesh = nmm_cover.structured_mesh((0.0, 0.0), (length, height), size, origin=origin)
    cover = nmm_cover.build_cover(mesh, rectangle(0.0, 0.0, length, height))
    x_node = mesh.nodes[cover.patch_node]
    fixed = np.zeros((cover.n_patches, model.dofs_per_patch), bool)
    fixed[np.abs(x_node[:, 0]) <= 1e-9 * length] = True
    return cover, fixed


def period(t, signal):
    """Mean period [s] from the upward and downward zero crossings of ``signal`` minus
    its mean (linear interpolation); NaN with fewer than three crossings."""
    s = np.asarray(signal) - np.mean(signal)
    k = np.nonzero(np.sign(s[1:]) != np.sign(s[:-1]))[0]
    k = k[s[k] != 0]
    if len(k) < 3:
        return float("nan")
    tc = t[k] - s[k] * (t[k + 1] - t[k]) / (s[k + 1] - s[k])
    return float(2 * (tc[-1] - tc[0]) / (len(tc) - 1))


def energy_drift(energy):
    """max |E(t) - E(0)| / |E(0)| over the run."""
    e = np.asarray(energy)
    return float(np.max(np.abs(e - e[0])) / abs(e[0]))


def tip_series(records, name="tip"):
    return {"t": records["t"].tolist(), "ux": records[name][:, 0].tolist(),
            "uy": records[name][:, 1].tolist()}
