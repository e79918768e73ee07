"""The Koyna gravity dam (paper section 5.3): the standard non-overflow section, its
concrete, and the short initial crack on its upstream face at the downstream slope's
change of angle (66.5 m), where the crack of the 1967 earthquake ran.

``koyna_dam_static``: the solid alone under hydrostatic water and its own weight, one
solve: the check that the hydrostatic load alone leaves the neck far below the concrete's
tensile strength, which is why the cracking scene must drive it. ``koyna_dam`` (the CLI's
``koyna-dam``): the crack growing inside the step under an overload ramp on the water's
body force and/or a harmonic ground acceleration, the water an SPH reservoir coupled to
the dam through virtual particles on its upstream face, or (``reservoir="hydrostatic"``)
the hydrostatic pressure on that face.
"""

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..errors import NeedsFloat64
from ..nmm import contact as nmm_contact
from ..nmm import cover as nmm_cover
from ..nmm import dynamics, elastic, fracturing
from ..nmm import scene as nmm_scene
from ..nmm import step as nmm_step
from ..nmm.model import SolidModel
from ..options import InterfaceOptions, SPHOptions
from ..params import Params
from ..scene import make_scene, make_solid_scene, rectangle
from ..sph.walls import VirtualParticles

#: the section's vertices [m]: base 70 m, crest 14.8 m, height 103 m, upstream face vertical,
#: the downstream slope changing at 66.5 m (Chopra & Chakrabarti 1973; some sources give a
#: 71 m base)
VERTICES = np.array([(0.0, 0.0), (70.0, 0.0), (19.25, 66.5), (14.8, 103.0), (0.0, 103.0)])
NECK = 66.5
#: the paper's concrete (E, nu, strengths) with Chopra & Chakrabarti's density (165 lb/ft^3)
CONCRETE = {"E": 35.0e9, "nu": 0.25, "rho": 2643.0, "t0": 3.0e6, "cohesion": 10.0e6, "phi_deg": 50.0}


def koyna_dam_static(mesh_size=2.0, *, water=100.0, crack_length=None, rho_w=1000.0, g=9.81, order=0,
                     E=CONCRETE["E"], nu=CONCRETE["nu"], rho=CONCRETE["rho"]):
    """The dam (plane strain, a cover of about ``mesh_size`` [m], adjusted so that mesh
    lines run along the base and the neck,
    ``order`` 0 or 1 covers) fixed on its base, under its weight and the hydrostatic
    pressure rho_w g (water - y) of ``water`` [m] on the upstream face, with a horizontal
    crack ``crack_length`` [m] (default one cell) into the upstream face at the neck; one
    static solve. Probe: the crack's tip."""
    mesh_size, width, crack_length = _geometry(mesh_size, water, crack_length, cells_off=0.0)
    mesh = nmm_cover.structured_mesh(VERTICES.min(axis=0), VERTICES.max(axis=0), mesh_size,
                                     origin=(0.0, NECK))
    tip = (crack_length, NECK)
    cover = nmm_cover.build_cover(mesh, VERTICES, cracks=[np.array([(0.0, NECK), tip])])
    model = SolidModel(order=order, plane="strain")
    material = elastic.Material(E=E, nu=nu, rho=rho, gravity=(0.0, -g))
    fixed, load = _base_and_water(cover, model, mesh_size, water, rho_w, g)
    return make_solid_scene(
        "koyna-dam-static", cover=cover, model=model, material=material, fixed=fixed, loads=[load],
        probes=[("crack_tip", tip)], info={"water": water, "mesh_size": mesh_size, "neck_width": width})


def _geometry(mesh_size, water, crack_length, cells_off):
    """The checked mesh size (a whole number of cells below the neck plus ``cells_off``: 0
    puts a mesh line on the neck, 0.5 runs the crack mid-cell, off the mesh lines), the
    neck's width and the crack's length (default one cell) [m]."""
    if not (mesh_size > 0 and 0 < water <= VERTICES[:, 1].max()):
        raise ValueError(f"mesh_size must be positive and the water between 0 and the crest, got "
                         f"{mesh_size}, {water}")
    size = NECK / (max(round(NECK / mesh_size - cells_off), 1) + cells_off)
    width = float(np.interp(NECK, [0.0, NECK], [VERTICES[1, 0], VERTICES[2, 0]]))
    crack_length = size if crack_length is None else crack_length
    if not 0 < crack_length < width:
        raise ValueError(f"the crack must be shorter than the neck ({width} m), got {crack_length}")
    return size, width, crack_length


def _base_and_water(cover, model, size, water, rho_w, g):
    """The fixed DOFs of the patches on the base and the hydrostatic pressure rho_w g (water -
    y) on the upstream face as point loads."""
    fixed = np.zeros((cover.n_patches, model.dofs_per_patch), bool)
    fixed[nmm_scene.patches_on(cover, (-size, 0.0), (VERTICES[1, 0] + size, 0.0))] = True

    def pressure(s):  # s along the face from the foot (0, 0) to the water line (0, water)
        return np.stack([rho_w * g * water * (1.0 - s), 0.0 * s], axis=1)

    return fixed, nmm_scene.edge_load(cover, (0.0, 0.0), (0.0, water), pressure)


def koyna_dam(mesh_size=2.0, *, water=100.0, crack_length=None, load_ramp=1.0, ground_amplitude=0.0,
              ground_frequency=3.0, t_end=6.0, dt=None, reservoir="sph", dx=None, reservoir_length=None,
              c0=None, alpha=0.05, kernel="wendland",
              rho_w=1000.0, g=9.81, E=CONCRETE["E"], nu=CONCRETE["nu"], rho=CONCRETE["rho"],
              t0=CONCRETE["t0"], cohesion=CONCRETE["cohesion"], phi_deg=CONCRETE["phi_deg"],
              tip_radius=3.0, direction_radius=8.0, spare_elements=80, spare_patches=160, crack_capacity=96,
              contact=True, fracture_energy=None, damping=None):
    """The Koyna dam cracking under an overload (paper section 5.3): the section on
    a fixed base (plane strain, constant covers of about ``mesh_size`` [m]), under its
    weight and the water, ``water`` [m] deep, on the upstream face, the water's body force
    scaled by the load factor 1 + ``load_ramp`` t (the standard overload analysis), and/or
    a horizontal harmonic ground acceleration of ``ground_amplitude`` [m/s^2] at
    ``ground_frequency`` [Hz] of the base and the reservoir alike, from the static
    equilibrium at t = 0.

    ``reservoir="sph"`` (default): the water is a weakly-compressible SPH reservoir
    ``reservoir_length`` [m] long (default ``water``, rounded to whole spacings) behind the
    dam, particles every ``dx`` [m] (default ``mesh_size``; rounded to divide ``water``),
    loading the upstream face through the paper's virtual particles (eq. 9 as printed, no
    hydrostatic wall term: that term's added mass is built on the uncut elements and cannot
    follow a crack) and eq. 10, rigid floor and back wall, ``kernel`` (default Wendland C2),
    delta-SPH, alpha; c0 [m/s] defaults to 10 sqrt(g_max water) with g_max the largest
    effective gravity of the run; dt defaults to the fluid's bound, which the solid shares.
    Returns a coupled :class:`~jaxfsi.scene.Scene`. ``reservoir="hydrostatic"``: the water's
    pressure on the face, rho_w g (water - y), no hydrodynamic part; dt defaults to 0.01 s;
    returns the solid scene.

    A horizontal crack ``crack_length`` [m] (default about one cell, its tip moved to the next element
    edge) into the upstream face at the neck (66.5 m), growing inside the step by
    Mohr-Coulomb with a tension cut-off (t0, cohesion, phi: the paper's concrete) on the
    mean stress within ``tip_radius`` [m] ahead of the tip, its direction from the mean
    within ``direction_radius`` [m] (fixed lengths, so that the criterion converges as the
    cover is refined: the stress at a sharp tip is singular). Newmark (gamma 0.6) at ``dt``
    [s] to ``t_end``; needs float64. ``contact``: the crack's faces push on each other where
    they close, with Coulomb friction (phi; :mod:`jaxfsi.nmm.contact`; a ``ContactRule``
    to set its penalty); ``fracture_energy``
    [J/m^2]: the grown faces are cohesive (linear softening from t0; None: traction-free
    once cut)."""
    size, width, crack_length = _geometry(mesh_size, water, crack_length, cells_off=0.5)
    if reservoir not in ("sph", "hydrostatic"):
        raise ValueError(f"reservoir must be 'sph' or 'hydrostatic', got {reservoir!r}")
    fluid_dt = dt  # the SPH reservoir's step (None: its bound), which the dam shares
    if dt is None and reservoir == "hydrostatic":
        dt = 0.01
    if not (load_ramp >= 0 and (dt is None or dt > 0) and t_end > 0):
        raise ValueError(f"load_ramp must be non-negative and dt, t_end positive, got {load_ramp}, {dt}, "
                         f"{t_end}")
    mesh = nmm_cover.structured_mesh(VERTICES.min(axis=0), VERTICES.max(axis=0), size)
    cover = nmm_cover.build_cover(mesh, VERTICES)
    model = SolidModel(order=0, plane="strain", damping=damping is not None)
    material = elastic.Material(E=E, nu=nu, rho=rho, gravity=(0.0, -g), t0=t0, cohesion=cohesion,
                                phi=np.deg2rad(phi_deg), damping=damping or 0.0)
    fixed, load = _base_and_water(cover, model, size, water, rho_w, g)
    # tol: steps a tip off its edge, well above float32's round-off at the dam's coordinates
    rule = fracturing.GrowthRule(radius=tip_radius, direction_radius=direction_radius, tol=1e-4 * size)
    scene = make_solid_scene(
        "koyna-dam", cover=cover, model=model, material=material, fixed=fixed, loads=[load],
        scheme=dynamics.dissipative(0.6), dt=dt, t_end=t_end, load_ramp=load_ramp,
        ground=(ground_amplitude, ground_frequency),
        cracks=[np.array([(-0.5 * size, NECK), (crack_length, NECK)])], growth_rule=rule,
        crack_capacity=crack_capacity, spare_elements=spare_elements, spare_patches=spare_patches,
        contact=_contact_rule(contact, fracture_energy),
        # PCG, not the dense factor: the factor would be refactorised at each growth event and
        # cost two triangular solves a step, several times PCG's time for the same answer
        options=dynamics.SolverOptions(dense_max_dofs=0), metrics=_metrics,
        save_every=None if dt is None else max(int(round(t_end / dt / 40)), 1),
        info={"water": water, "mesh_size": size, "neck_width": width, "load_ramp": load_ramp,
              "ground": (ground_amplitude, ground_frequency), "contact": bool(contact),
              "fracture_energy": fracture_energy, "reservoir": reservoir})
    u0, info = _equilibrium(scene)
    if not bool(info.converged):
        message = (f"the dam's static equilibrium at t = 0 did not converge (relative residual "
                   f"{float(info.cg_residual):.2g})")
        if u0.dtype != jnp.float64:
            raise NeedsFloat64(message + ": run it in float64 (--x64)")
        raise ValueError(message)
    scene = eqx.tree_at(lambda s: s.solid.u0, scene, u0)
    if reservoir == "hydrostatic":
        return scene
    return _with_reservoir(scene, water, reservoir_length or water, dx or size, rho_w, g, c0, alpha,
                           kernel, load_ramp, ground_amplitude, t_end, fluid_dt)


def _with_reservoir(dam, water, length, dx, rho_w, g, c0, alpha, kernel, load_ramp, ground_amplitude, t_end,
                    dt):
    """The coupled scene: ``dam`` (its static equilibrium under the hydrostatic face load at
    t = 0, that load taken off: the water now loads it through its virtual particles on the
    upstream face) beside an SPH reservoir ``length`` x ``water`` [m] at rest (hydrostatic
    pressure), rigid floor and back wall."""
    if not (length > 0 and dx > 0):
        raise ValueError(f"reservoir_length and dx must be positive, got {length}, {dx}")
    dx = water / max(round(water / dx), 1)  # a whole number of spacings deep: the water fills to its level
    length = max(round(length / dx), 1) * dx  # and long: the back wall off the lattice
    dam = eqx.tree_at(lambda s: (s.solid.load_points, s.solid.load_forces), dam,
                      (jax.tree.map(lambda a: a[:0], dam.solid.load_points), dam.solid.load_forces[:0]))
    g_max = g * (1.0 + load_ramp * t_end) + abs(ground_amplitude)
    c0 = 10.0 * math.sqrt(g_max * water) if c0 is None else c0
    top = VERTICES[:, 1].max()
    margin = 4.0 * dx
    return make_scene(
        "koyna-dam", dx=dx, fluid=[rectangle(-length, 0.0, 0.0, water)],
        walls=[np.array([[-length, top], [-length, 0.0], [0.0, 0.0]])],
        lower=(-length - margin, -margin), upper=(margin, top + 0.5 * water),
        params=Params(rho0=rho_w, c0=c0, alpha=alpha, gravity=(0.0, -g)),
        initial_pressure=lambda x: rho_w * g * (water - x[:, 1]), v_ref=math.sqrt(2.0 * g_max * water),
        t_end=t_end, dt=dt,
        sph=SPHOptions(kernel, wall_model=VirtualParticles(hydrostatic=False), delta_sph=True),
        solid=dam, wetted=[np.array([[0.0, 0.0], [0.0, top]])], interface=InterfaceOptions("pressure"),
        metrics=_metrics, info=dict(dam.info) | {"reservoir": "sph", "dx": dx, "reservoir_length": length,
                                                 "c0": c0},
    )


def _contact_rule(contact, fracture_energy):
    if isinstance(contact, nmm_contact.ContactRule):
        return contact
    return nmm_contact.ContactRule(fracture_energy=fracture_energy) if contact else None


@jax.jit
def _equilibrium(scene):
    """The static displacement under the loads at t = 0 on the cracked topology, and the
    solve's :class:`~jaxfsi.nmm.dynamics.StepInfo`."""
    solid, material = scene.solid, scene.params
    S = solid.structure
    f = nmm_step.external_force(solid, material)
    matrix_free = dataclasses.replace(solid.discretisation, aggregates=None, pattern=None)
    return dynamics.static_solve(matrix_free, material, f, solid.u0, S.options)


def _metrics(scene, records, state, frames):
    """The load the run was driven by, stated."""
    ramp, (amplitude, frequency) = scene.get("load_ramp"), scene.get("ground")
    depth = scene.get("water")
    water = (f"the SPH reservoir's gravity ({depth} m of water)" if scene.get("reservoir") == "sph"
             else f"the water's hydrostatic pressure ({depth} m deep)")
    load = (f"{water} times 1 + {ramp} t [1/s] and a horizontal ground acceleration {amplitude} "
            f"sin(2 pi {frequency} t) [m/s^2], the dam's weight constant, from the static equilibrium at "
            f"t = 0")
    return {"load": load, "load_ramp_per_s": ramp, "ground_acceleration_m_s2": amplitude,
            "ground_frequency_hz": frequency}, {}
