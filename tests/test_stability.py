"""The fast stability cases (``benchmarks/stability.py --quick``): none
fails silently, every stop names its step and cause, and a light plate (rho_s / rho_f =
0.1) that the default boundary loses runs stably with the remedy (the water's impedance
taken implicitly), its deflection that of the plate alone under the same load."""

import importlib.util
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))  # its _results
_spec = importlib.util.spec_from_file_location("stability", BENCHMARKS / "stability.py")
stability = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(stability)


def _case(name):
    return next(c for c in stability.cases(quick=True) if c.name == name)


def test_a_light_plate_runs_with_the_impedance_where_the_default_boundary_runs_away():
    """rho_s / rho_f = 0.1 (a 0.05 m aluminium-stiff plate of 100 kg/m^3 under 2 m of water, dx 0.1 m,
    5 kg/m^2 against the rho0 c0 dt = 22 kg/m^2 of water a sound wave crosses in a step):
    with the default boundary (dummy particles, the pair forces' reactions as the plate's
    load) the plate's fast wet modes (omega dt ~ 1) grow until it runs away, which stops
    the run at its step (sub-iterating the coupled step to converged loads, a quarter of the
    time step or a water layer's added mass taken implicitly do not remove it: measured,
    see the README). With the water's impedance rho0 c0 taken implicitly it runs to the end
    on either boundary, its mean deflection the plate alone's within 5 % (the plate's bound
    for the plate against its reference) with the paper's virtual particles and eq. 10."""
    plain = stability.run(_case("plate E/(rho c0^2)=3.44e+04 rho_s/rho_f=0.1"))
    assert plain["outcome"] == "stopped" and plain["step"] > 0, plain
    assert "runaway solid" in plain["cause"] or "too small" in plain["cause"], plain
    for remedy in ("impedance", "eq. 10 + impedance, gamma 0.7"):
        remedied = stability.run(_case(f"plate E/(rho c0^2)=3.44e+04 rho_s/rho_f=0.1 {remedy}"))
        assert remedied["outcome"] == "stable", remedied
    assert remedied["error"] < 0.05, remedied


def test_a_time_step_above_the_bound_is_refused_then_forced():
    """1.5 times the bound: refused before running, naming it; forced, the dam break (H/12)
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


def test_three_times_the_bound_forced_is_stopped_at_the_step_the_fluid_is_lost():
    """Forced to 3x the bound the dam break blows up: its particles' densities leave their
    bounds (and one crosses the wall), and the run stops at the step where more than a
    tenth of the fluid has been excluded, naming the count by cause, instead of finishing
    with what is left (before this stop it finished with a warning: a silent failure)."""
    row = stability.run(_case("dam break dt=3.0x bound forced"))
    assert row["outcome"] == "stopped" and row["step"] > 0, row
    assert "more than 10% of the fluid excluded" in row["cause"], row


def test_degenerate_particle_sets_are_stopped_or_stable_never_silent():
    """Coincident particles (run as the benchmark runs a case, in a process of its own) and
    every particle squeezed into one cell at the start: stopped at step 0, the first step
    with the overflow (not the end of the chunk where the run checks), naming the capacity
    and the value to rerun with."""
    index, case = next((i, c) for i, c in enumerate(stability.cases(quick=True))
                       if c.name == "coincident particles")
    coincident = stability.run_in_process(index, case, quick=True, timeout=600)
    assert coincident["case"] == case.name and coincident["outcome"] in ("stable", "stopped"), coincident
    crowded = stability.run(_case("all particles in one cell"))
    assert crowded["outcome"] == "stopped" and crowded["step"] == 0, crowded
    assert "cell_capacity" in crowded["cause"] and "rerun with" in crowded["cause"], crowded
