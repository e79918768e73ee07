"""Options given by object or by name: the one rule for every choice a user types
("wendland", "dummy", "strain", "svk", ...), so that an unknown name or a wrong type
is refused with the same clear message before any compute; and the rule for a number
that must be positive."""

import math


def chosen(label: str, value, base: type, names: dict):
    """``value`` if it is a ``base``, else the object its name stands for in ``names``."""
    if isinstance(value, str):
        if value not in names:
            raise ValueError(f"{label} must be one of {sorted(names)} or a {base.__name__}, got {value!r}")
        return names[value]
    if not isinstance(value, base):
        raise TypeError(f"{label} must be a {base.__name__}, got {type(value).__name__}")
    return value


def positive(name: str, value) -> None:
    """Refuse ``value`` unless it is a finite positive number (``ValueError`` naming ``name``)."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
