"""Cohesive crack faces (:mod:`jaxfsi.nmm.contact`) and the calibration of the tensile
strength t0 through them: a plate with a bonded joint right across it (a cohesive crack
with the material's t0 and a fracture energy G_f, linear softening), its base fixed, its
top pulled by a traction that ramps up until the joint softens and the top piece flies
off. The joint's mouth opening depends smoothly on t0 (d(opening)/d t0 by reverse mode
through this run matched central differences to 2e-4 at a 1e-6 step, 5e-5 at 1e-7,
measured once: the faces' branch switches, elastic to softening, are kinks; the t0
gradient checked in CI is the cracking run's, ``test_fracturing.py``), and the calibration
helper fits t0 to the opening record of a run at t0 = 1 MPa from a start at 0.8 MPa. (A
module of its own beside ``test_contact.py``: its constants and fixture are not that
module's.)"""

import jax
import numpy as np
import pytest

import jaxfsi
from jaxfsi import calibrate
from jaxfsi.nmm import contact, cover, dynamics, elastic, fracturing
from jaxfsi.nmm import scene as nmm_scene
from jaxfsi.nmm.model import SolidModel

H, JOINT, T0, N_STEPS, DT = 0.2, 0.5, 1.0e6, 45, 1e-3


@pytest.fixture(scope="module")
def scene():
    mesh = cover.structured_mesh((0.0, 0.0), (1.0, 1.0), H)
    body = cover.build_cover(mesh, np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float))
    material = elastic.Material(E=1e9, nu=0.2, rho=1000.0, t0=T0, cohesion=1e9, phi=np.radians(30.0))
    fixed = np.zeros((body.n_patches, 2), bool)
    fixed[nmm_scene.patches_on(body, (0, 0), (1, 0))] = True
    top = nmm_scene.edge_load(body, (0, 1), (1, 1), lambda s: np.stack([0 * s, 0.2 * T0 + 0 * s], axis=1))
    return jaxfsi.make_solid_scene(
        "joint", cover=body, model=SolidModel(order=0, plane="stress"), material=material,
        fixed=fixed, loads=[top], scheme=dynamics.dissipative(0.6), dt=DT, t_end=N_STEPS * DT,
        load_ramp=120.0,  # the traction 0.2 t0 (1 + 120 t): t0 at 33 ms, 1.28 t0 at the end (45 ms)
        cracks=[np.array([[-0.05, JOINT], [1.05, JOINT]])], growth_rule=fracturing.GrowthRule(0.3, 0.8, 1e-9),
        spare_elements=20, spare_patches=30,
        contact=contact.ContactRule(fracture_energy=50.0, bonded=True, iterations=8))


def _opening(scene, t0):
    _, rec = jaxfsi.rollout(scene, scene.params.replace(t0=t0), N_STEPS)
    return rec.solid.crack.opening[:, 0]


_record = jax.jit(_opening)


def test_joint_opens_once_the_traction_passes_t0(scene):
    record = np.asarray(_record(scene, T0))
    t = DT * np.arange(1, N_STEPS + 1)
    traction = 0.2 * T0 * (1 + 120.0 * t)
    # bonded (the penalty's elastic opening, t0 / k_n = 2e-6 m at most) below t0 ...
    assert np.max(record[traction < 0.95 * T0]) < 2.5e-6
    # ... and open by far more than w_c = 2 G_f / t0 = 1e-4 m by the end
    assert record[-1] > 100 * 2 * 50.0 / T0


def test_calibration_fits_t0_to_an_opening_record(scene):
    target = _record(scene, T0)
    loss = calibrate.record_loss(scene, N_STEPS, lambda final, rec: rec.solid.crack.opening[:, 0], target)
    fit = calibrate.calibrate(loss, scene.params, "t0", start={"t0": 0.8 * T0},
                              bounds={"t0": (0.4 * T0, 2.5 * T0)}, max_iterations=3)
    assert fit.history[-1]["loss"] < 1e-3 * fit.history[0]["loss"]
    assert fit.final["t0"] == pytest.approx(T0, rel=5e-3)
