"""A step carries only the physics its scene uses: the jaxpr of one
step, walked into every sub-jaxpr (conds, loops, nested jits), holds no trace of what the
scene leaves out. The parts are found by their primitives (the CG solve is a ``while``
loop, the cell list a ``sort``) and by the named scopes the modules open (``nmm``,
``neighbors``, ``fracture``, ``contact``, ``crack_faces``, ``delta_sph``, ``shepard``,
``artificial_viscosity``);
each absence is checked beside a scene where the part is present, so the check can fail.
"""

import collections

import jax
import jax.extend
import numpy as np
from helpers import small_tank

import jaxfsi
from jaxfsi import step as step_mod
from jaxfsi.nmm import contact, cover, dynamics, elastic, fracturing
from jaxfsi.nmm import scene as nmm_scene
from jaxfsi.nmm.model import SolidModel


def _contents(closed):
    """(primitive counts, named scopes) of a closed jaxpr and all its sub-jaxprs."""
    primitives, scopes = collections.Counter(), set()

    def walk(jaxpr):
        for eqn in jaxpr.eqns:
            primitives[eqn.primitive.name] += 1
            scopes.update(str(eqn.source_info.name_stack).split("/"))
            for value in eqn.params.values():
                for sub in value if isinstance(value, (list, tuple)) else [value]:
                    if isinstance(sub, jax.extend.core.ClosedJaxpr):
                        walk(sub.jaxpr)
                    elif isinstance(sub, jax.extend.core.Jaxpr):
                        walk(sub)

    walk(closed.jaxpr)
    return primitives, scopes


def _step(scene):
    """What one composed step of ``scene`` holds (:func:`_contents`)."""
    params = scene.params
    constants = jax.jit(step_mod.init)(scene, params)
    state = jax.jit(step_mod.initial_state)(scene, params, constants)
    return _contents(jax.make_jaxpr(lambda s: step_mod.step(scene.parts, params, constants, s))(state))


def _cracked_block():
    """A small dynamic solid with a crack right through it and contact on its faces."""
    mesh = cover.structured_mesh((0.0, 0.0), (1.0, 0.6), 0.1)
    body = cover.build_cover(mesh, jaxfsi.rectangle(0.0, 0.0, 1.0, 0.6))
    fixed = np.zeros((body.n_patches, 2), bool)
    fixed[nmm_scene.patches_on(body, (0, 0), (1, 0))] = True
    material = elastic.Material(E=1e10, nu=0.25, rho=2000.0, gravity=(0.0, -9.81), t0=1e6, cohesion=1e6,
                                phi=0.5)
    return jaxfsi.make_solid_scene(
        "block", cover=body, model=SolidModel(order=0, plane="strain"), material=material,
        fixed=fixed, scheme=dynamics.dissipative(0.6), dt=1e-3, t_end=0.01,
        cracks=[np.array([[-0.05, 0.35], [0.5, 0.35]])], growth_rule=fracturing.GrowthRule(0.15, 0.4, 1e-9),
        spare_elements=20, spare_patches=30, contact=contact.ContactRule())


def test_a_fluid_only_step_has_no_solver_loop_and_no_solid():
    primitives, scopes = _step(small_tank())
    assert primitives["sort"] >= 1 and "neighbors" in scopes  # the cell list is there
    assert primitives["while"] == 0 and primitives["custom_linear_solve"] == 0  # no CG
    assert not {"nmm", "fracture", "contact", "crack_faces"} & scopes


def test_a_solid_only_step_has_no_neighbour_search():
    primitives, scopes = _step(jaxfsi.scenes.cantilever(mesh_size=0.05, dynamic=True))
    assert primitives["while"] >= 1 and "nmm" in scopes  # the CG solve is there
    assert primitives["sort"] == 0 and "neighbors" not in scopes
    assert not {"fracture", "contact"} & scopes


def test_a_step_without_cracks_has_no_fracture_contact_or_crack_faces():
    _, plain = _step(jaxfsi.scenes.hydrostatic_plate(dx=0.1, water=1.0, kernel="wendland"))
    assert "nmm" in plain and not {"fracture", "contact", "crack_faces"} & plain
    _, cracking = _step(_cracked_block())
    assert {"fracture", "contact"} <= cracking
    _, block = _step(jaxfsi.scenes.hanging_block(t_end=0.01))
    assert {"fracture", "crack_faces"} <= block and "contact" not in block  # its faces only part


def _column(**switches):
    """A small water column in a box (rigid walls), its optional SPH terms set by ``switches``."""
    box = np.array([[0.0, 0.5], [0.0, 0.0], [0.4, 0.0], [0.4, 0.5]])
    return jaxfsi.make_scene("column", dx=0.05, fluid=[jaxfsi.rectangle(0.0, 0.0, 0.2, 0.2)], walls=[box],
                             lower=(-0.1, -0.1), upper=(0.5, 0.6), v_ref=2.0, t_end=0.01,
                             params=jaxfsi.Params(gravity=(0.0, -9.81)), sph=jaxfsi.SPHOptions(**switches))


def test_switched_off_fluid_terms_leave_no_trace():
    terms = {"delta_sph", "shepard", "artificial_viscosity"}
    _, on = _step(_column(delta_sph=True, shepard_every=30, artificial_viscosity=True))
    assert terms <= on
    _, off = _step(_column(delta_sph=False, shepard_every=0, artificial_viscosity=False))
    assert not terms & off
