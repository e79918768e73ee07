"""What several test modules share: central differences (the reference every gradient
test compares against) and the small scenes the fast tests build."""

import jaxfsi


def central_difference(f, x: float, h: float) -> float:
    """(f(x + h) - f(x - h)) / (2 h): the derivative of a scalar function of a float, its
    error O(h^2) plus the round-off of f over h."""
    return (float(f(x + h)) - float(f(x - h))) / (2 * h)


def small_tank(**options):
    """The hydrostatic tank at dx 0.05 m, 0.3 m of water, rigid walls (60 particles): the
    fast fluid scene of the input, gradient and pruning tests; ``options`` its keywords."""
    return jaxfsi.scenes.hydrostatic_tank(**{"dx": 0.05, "depth": 0.3, "walls": "rigid", **options})
