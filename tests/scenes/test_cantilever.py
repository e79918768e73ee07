"""The cantilever (:mod:`jaxfsi.scenes.cantilever`): statics against Timoshenko with its
convergence order, its period and Newmark's energy over ten periods, soft and stiff solids,
and nearly incompressible plane strain reporting its locking."""

import numpy as np
import pytest

import jaxfsi
from jaxfsi.scenes.cantilever import cantilever


def test_cantilever_static_against_timoshenko_with_its_convergence_order():
    tips, errors = [], []
    for h in (0.05, 0.025, 0.0125):  # H/2, H/4, H/8, linear covers
        m = jaxfsi.simulate(cantilever(mesh_size=h)).summary["metrics"]
        tips.append(m["tip_deflection_m"])
        errors.append(m["tip_deflection_rel_error"])
    # Observed order from successive differences (the 2D clamped beam converges to a value
    # 0.2 % below beam theory, so the error against Timoshenko levels off there).
    order = np.log2((tips[1] - tips[0]) / (tips[2] - tips[1]))
    assert errors[-1] < 0.01 and order >= 1.0
    nonconforming = jaxfsi.simulate(cantilever(mesh_size=0.025, conforming=False)).summary
    assert nonconforming["metrics"]["tip_deflection_rel_error"] < 0.02


def test_cantilever_period_and_newmark_energy_over_ten_periods():
    summary = jaxfsi.simulate(cantilever(mesh_size=0.05, dynamic=True, steps_per_period=25)).summary
    m = summary["metrics"]
    assert m["period_rel_error"] < 0.03
    assert m["energy_drift_rel"] < 1e-3
    assert summary["cg_converged"]


@pytest.mark.parametrize("young", [1e3, 2e11])
def test_soft_and_stiff_solids_converge_and_scale_as_one_over_e(young):
    m = jaxfsi.simulate(cantilever(E=young, load=young * 1e-8, mesh_size=0.05)).summary
    assert m["cg_converged"] and m["finite"]
    assert m["metrics"]["tip_deflection_rel_error"] < 0.02


def test_nearly_incompressible_plane_strain_reports_its_locking():
    errors = {}
    for order in (0, 1):
        s = jaxfsi.simulate(cantilever(nu=0.499, plane="strain", mesh_size=0.025, order=order)).summary
        assert np.isfinite(s["metrics"]["tip_deflection_m"])
        errors[order] = s["metrics"]["tip_deflection_rel_error"]
    # Constant covers (CST) lock: far stiffer than the beam; linear covers much less so.
    assert errors[0] > 0.5 and errors[1] < errors[0]
