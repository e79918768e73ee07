"""Measured reference data shipped with the package (copies of the project's
``shared/reference`` files, each header naming its source) and how to compare with it."""

import dataclasses
from importlib import resources

import numpy as np


@dataclasses.dataclass(frozen=True)
class Unavailable:
    """A metric the run cannot give — its window, or the reference event it is compared
    at, lies past the run's end — and why; ``summary.json`` writes it as null, the reason
    under ``"unavailable"``."""

    reason: str


def load(name):
    """Columns of a reference CSV in ``jaxfsi/data`` as a dict of numpy arrays, sorted by
    the first column (digitised points come unsorted)."""
    text = resources.files("jaxfsi").joinpath("data", name).read_text()
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    header = lines[0].split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    data = data[np.argsort(data[:, 0], kind="stable")]
    return {key: data[:, k] for k, key in enumerate(header)}


def buchner_p1():
    """Buchner (2002): t_star = t sqrt(g/H), p_star = p/(rho g H) at sensor P1."""
    return load("dam_break_buchner_p1.csv")


def martin_moyce_front():
    """Martin & Moyce (1952), column height 2a: t_star = t sqrt(g/a), x_star = x/a."""
    return load("dam_break_martin_moyce_front.csv")


def turek_hron_csm3():
    """Turek & Hron (2006) CSM3: t_s, ux_m, uy_m of the beam's free-end midpoint."""
    return load("turek_hron_csm3_tip.csv")


def antoci_gate():
    """Antoci, Gallati & Sibilla (2007): t_s, ux_m, uy_m of the rubber gate's free end."""
    return load("elastic_gate_antoci_tip.csv")


def oscillation(t, y, window):
    """Mean, amplitude ((max - min) / 2) and frequency [Hz] of ``y`` over the time
    ``window`` = (t0, t1); the frequency from the spacing of the upward and downward
    crossings of the mean (linear interpolation)."""
    keep = (t >= window[0]) & (t <= window[1])
    t, y = np.asarray(t)[keep], np.asarray(y)[keep]
    lo, hi = float(np.min(y)), float(np.max(y))
    mean = 0.5 * (lo + hi)
    s = y - mean
    k = np.nonzero(np.sign(s[1:]) != np.sign(s[:-1]))[0]
    k = k[s[k] != 0]
    freq = float("nan")
    if len(k) >= 3:
        tc = t[k] - s[k] * (t[k + 1] - t[k]) / (s[k + 1] - s[k])
        freq = float((len(tc) - 1) / (2 * (tc[-1] - tc[0])))
    return mean, 0.5 * (hi - lo), freq


def rel_error(value, ref):
    """|value - ref| / |ref|; an :class:`Unavailable` value stays so."""
    return value if isinstance(value, Unavailable) else abs(value - ref) / abs(ref)


def first_above(t, y, level):
    """First t (in time order) where y exceeds ``level``, or None."""
    above = np.nonzero(np.asarray(y) > level)[0]
    return float(np.asarray(t)[above[0]]) if above.size else None


def window_mean(t, y, t0, t1, n=2001, time="t"):
    """Time average of the piecewise-linear y(t) over [t0, t1] (irregular samples welcome);
    :class:`Unavailable` if the samples end before t1 (``time``: the time's name, for the
    reason)."""
    if np.asarray(t)[-1] < t1 * (1 - 1e-9):
        return Unavailable(f"the run ended at {time} = {float(np.asarray(t)[-1]):.4g}, before its window "
                           f"{time} in [{t0:g}, {t1:g}] ended")
    grid = np.linspace(t0, t1, n)
    return float(np.mean(np.interp(grid, np.asarray(t), np.asarray(y))))


def wall_crossings(frames, lower, upper):
    """Most fluid particles found beyond the wall faces (outside [lower, upper]) in any saved
    frame: a particle that crossed a wall."""
    lo, hi = np.asarray(lower), np.asarray(upper)
    worst = 0
    for _, x, _, active in frames:
        outside = np.any((x < lo) | (x > hi), axis=1) & active
        worst = max(worst, int(outside.sum()))
    return worst
