"""What several built-in scenes share: materials, the NMM tank walls, a rectangular body
clamped at x = 0 on a cover that may or may not follow its edges, and the period of a recorded oscillation."""

import math

import numpy as np

from .. import reference
from ..nmm import cover as nmm_cover
from ..nmm import dynamics
from ..nmm import scene as nmm_scene
from ..nmm.model import SolidModel
from ..scene import make_solid_scene, rectangle

#: Concrete (normal-weight, C30/37 class of EN 1992-1-1: E_cm = 33 GPa, nu = 0.2,
#: 2400 kg/m^3): the tank walls' default material.
CONCRETE = {"E": 3.3e10, "nu": 0.2, "rho": 2400.0}


def tank_walls(width, height, wall, mesh_size, order, material, dt, t_end, newmark_gamma, probes):
    """A U-shaped tank ``width`` x ``height`` inside, walls ``wall`` thick [m] (plane strain)
    on a cover of ``mesh_size`` [m], its outer bottom face fixed, under its own weight,
    stepped by dissipative Newmark; ``probes`` pairs (name, point)."""
    body = np.array([[-wall, -wall], [width + wall, -wall], [width + wall, height], [width, height],
                     [width, 0.0], [0.0, 0.0], [0.0, height], [-wall, height]])
    mesh = nmm_cover.structured_mesh((-wall, -wall), (width + wall, height), mesh_size,
                                     origin=(-wall, -wall))
    cover = nmm_cover.build_cover(mesh, body)
    model = SolidModel(order=order, plane="strain")
    fixed = np.zeros((cover.n_patches, model.dofs_per_patch), bool)
    fixed[nmm_scene.patches_on(cover, (-wall, -wall), (width + wall, -wall))] = True
    return make_solid_scene("tank-walls", cover=cover, model=model, material=material, fixed=fixed,
                                    probes=probes, scheme=dynamics.dissipative(newmark_gamma), dt=dt,
                                    t_end=t_end)


def clamped_beam(length, height, mesh_size, conforming, model: SolidModel, corner=(0.0, 0.0)):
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
    :class:`~jaxfsi.reference.Unavailable` with fewer than three crossings of its mean."""
    freq = reference.oscillation(t, signal, (t[0], t[-1]))[2]
    if math.isnan(freq):
        return reference.Unavailable(f"fewer than three crossings of the mean by {float(t[-1]):.4g} s: "
                                     "not a period yet")
    return 1.0 / freq


def energy_drift(energy):
    """max |E(t) - E(0)| / |E(0)| over the run."""
    e = np.asarray(energy)
    return float(np.max(np.abs(e - e[0])) / abs(e[0]))


def tip_series(records, name="tip"):
    """The probe ``name``'s displacement as ``summary.json``'s series {t, ux, uy}."""
    return {"t": records["t"].tolist(), "ux": records[name][:, 0].tolist(),
            "uy": records[name][:, 1].tolist()}
