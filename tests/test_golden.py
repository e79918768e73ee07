"""Every built-in scene reproduces its recorded short run (``tests/golden.py``): each
recorded summary entry, record, series and final field to 1e-12 relative, so that a
change of the code's shape cannot change a result unnoticed."""

import json
import math

import golden
import pytest

RTOL = 1e-12
RECORDED = json.loads(golden.DATA.read_text())


def _close(a, b, scale, rtol):
    """a == b to ``rtol`` relative to ``scale`` (exact where both are not numbers)."""
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, (int, float)) or a is None:
        return a == b
    if b is None:
        return not math.isfinite(a)
    return abs(a - b) <= rtol * abs(scale)


def _digest_mismatch(got, want, rtol):
    """Which sums of a digest differ: the signed weighted sum to rtol of its absolute one."""
    bad = [k for k in ("size", "n_nonfinite") if got[k] != want[k]]
    bad += [k for k in ("abs", "sq", "weighted_abs") if not _close(got[k], want[k], want[k], rtol)]
    if not _close(got["weighted"], want["weighted"], want["weighted_abs"], rtol):
        bad.append("weighted")
    return bad


def _mismatches(case: str, part: str, got: dict, want: dict) -> dict:
    """Every recorded entry reproduced (a run may report entries the record has not): the
    entries that are missing or differ."""
    wrong = {name: "missing" for name in sorted(set(want) - set(got))}
    for name, value in want.items():
        if name not in got:
            continue
        rtol = golden.TOLERANCES.get((case, part, name), RTOL)
        if isinstance(value, dict) and "weighted" in value:
            bad = _digest_mismatch(got[name], value, rtol)
            if bad:
                wrong[name] = {k: (got[name][k], value[k]) for k in bad}
        elif not _close(got[name], value, value if isinstance(value, (int, float)) else 0, rtol):
            wrong[name] = (got[name], value)
    return wrong


def test_tolerances_are_few_and_tight():
    assert len(golden.TOLERANCES) <= 3 and max(golden.TOLERANCES.values(), default=0.0) <= 1e-9


def _reproduced(case: str):
    got = json.loads(json.dumps(golden.strict(golden.run(case))))
    want = RECORDED[case]
    assert got["n_steps"] == want["n_steps"]
    parts = ("summary", "series", "records", "final")
    wrong = {part: _mismatches(case, part, got[part], want[part]) for part in parts}
    wrong = {part: w for part, w in wrong.items() if w}
    assert not wrong, f"{case}: {wrong}"


#: the cases by what the scene couples, a class each (the suite's workers take a class at a
#: time: pytest-xdist's loadscope), so that the four groups run side by side
UNCOUPLED = ("tank-rigid-dummy", "tank-rigid-virtual", "dam-break", "dam-break-virtual-wendland",
             "cantilever-static", "cantilever-dynamic", "cantilever-order0", "oscillating-plate", "csm3-beam")
WALLS_AND_PLATES = ("tank-nmm", "dam-break-elastic", "hydrostatic-plate", "hydrostatic-plate-impedance")
GATES_AND_CRACKS = ("elastic-gate", "elastic-gate-relaxed", "hanging-block")
KOYNA = ("koyna-hydrostatic", "koyna-sph")


def test_every_case_is_in_one_group():
    groups = UNCOUPLED + WALLS_AND_PLATES + GATES_AND_CRACKS + KOYNA
    assert sorted(groups) == sorted(golden.CASES)


def _group(cases: tuple[str, ...], what: str):
    """A class of the golden runs of ``cases``."""
    @pytest.mark.parametrize("case", cases)
    def test_golden_run(self, case):
        _reproduced(case)

    return type("Group", (), {"__doc__": what, "test_golden_run": test_golden_run})


TestUncoupled = _group(UNCOUPLED, "A fluid alone, a solid alone.")
TestWallsAndPlates = _group(WALLS_AND_PLATES, "A fluid in elastic walls or on an elastic plate.")
TestGatesAndCracks = _group(GATES_AND_CRACKS, "A fluid through an elastic gate; a block cut free by a crack.")
TestKoyna = _group(KOYNA, "The Koyna dam cracking, under a hydrostatic load and beside an SPH reservoir.")
