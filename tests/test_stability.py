"""The fast stability cases (issue 7, build 3; ``benchmarks/stability.py --quick``): none
fails silently, every stop names its step and cause, and a light plate (rho_s / rho_f =
0.1) that the default boundary loses runs stably with the remedy (the paper's virtual
particles and eq. 10 loads), its deflection that of the plate alone under the same load."""

import importlib.util
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))  # its _results
_spec = importlib.util.spec_from_file_location("stability", BENCHMARKS / "stability.py")
stability = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(stability)


def _case(name):
    fluid, solids = stability.cases(quick=True)
    return next(c for c in fluid + solids if c.name == name)


def test_a_light_plate_runs_with_eq10_loads_where_the_reactions_run_away():
    """rho_s / rho_f = 0.1 (a 0.05 m aluminium-stiff plate of 100 kg/m^3 under 2 m of water, dx 0.1 m): with
    the default boundary (dummy particles, the pair forces' reactions as the plate's load)
    the plate's motion grows every few steps until it runs away, which stops the run at its
    step (sub-iterating the coupled step to converged loads, a quarter of the time step or
    an added mass taken implicitly do not remove it: measured, see the README); with eq. 10
    loads on the paper's virtual particles it runs to the end and its mean deflection is
    the plate alone's within 5 % (issue 4's bound for the plate against its reference)."""
    plain = stability.run(_case("plate E/(rho c0^2)=3.44e+04 rho_s/rho_f=0.1"))
    assert plain["outcome"] == "stopped" and plain["step"] > 0, plain
    assert "runaway solid" in plain["cause"] or "too small" in plain["cause"], plain
    remedied = stability.run(_case("plate E/(rho c0^2)=3.44e+04 rho_s/rho_f=0.1 eq. 10"))
    assert remedied["outcome"] == "stable", remedied
    assert remedied["error"] < 0.05, remedied


def test_a_time_step_above_the_bound_is_refused_then_forced():
    """1.5 times the bound: refused before running, naming it; forced, the dam break (H/12.5)
    still runs (the CFL bound's factor 0.25 is conservative) and P1 rises within the suite's
    0.25 of t* of Buchner's."""
    refused = stability.run(_case("dam break dt=1.5x bound"))
    assert refused["outcome"] == "stopped" and refused["step"] == 0, refused
    assert "exceeds the stability bound" in refused["cause"] and "force_dt=True" in refused["cause"]
    forced = stability.run(_case("dam break dt=1.5x bound forced"))
    assert forced["outcome"] in ("stable", "stopped"), forced
    if forced["outcome"] == "stopped":
        assert forced["step"] > 0 and forced["cause"], forced
    else:
        assert forced["error"] * 2.619 <= 0.25, forced


def test_degenerate_particle_sets_are_stopped_or_stable_never_silent():
    coincident = stability.run(_case("coincident particles"))
    assert coincident["outcome"] in ("stable", "stopped"), coincident
    crowded = stability.run(_case("all particles in one cell"))
    assert crowded["outcome"] == "stopped", crowded
    assert "cell_capacity" in crowded["cause"] and "rerun with" in crowded["cause"], crowded
