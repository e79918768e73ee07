"""Built-in scenes: each is a function returning a :class:`jaxfsi.Scene` (a fluid, a solid,
or both and their interface); its keywords are its options."""

import dataclasses
import functools
import inspect

from . import cantilever as _cantilever
from . import csm3_beam as _csm3_beam
from . import dam_break as _dam_break
from . import elastic_gate as _elastic_gate
from . import hanging_block as _hanging_block
from . import hydrostatic_plate as _hydrostatic_plate
from . import hydrostatic_tank as _hydrostatic_tank
from . import koyna_dam as _koyna_dam
from . import oscillating_plate as _oscillating_plate


def recorded(name, function):
    """``function`` that also records, in the scene's ``info``, its CLI ``name``
    ("registered") and every keyword it was built with, defaults included ("options"):
    what ``summary.json`` needs to build it again."""
    signature = inspect.signature(function)

    @functools.wraps(function)
    def build(*args, **kwargs):
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        _numbers(name, signature, bound.arguments)
        scene = function(*args, **kwargs)
        options = tuple((key, _hashable(value)) for key, value in bound.arguments.items())
        return dataclasses.replace(scene, info=scene.info + (("registered", name), ("options", options)))

    return build


#: keywords that take a number or None (their default) in every scene that has them
NUMBERS = ("dx", "mesh_size", "t_end", "dt", "c0", "skin")


def _numbers(name, signature, arguments):
    """Refuse, naming it, a keyword given text or another type where its default (or
    :data:`NUMBERS`) says a number, before anything is built."""
    for key, value in arguments.items():
        default = signature.parameters[key].default
        numeric = (isinstance(default, (int, float)) and not isinstance(default, bool)) or (
            default is None and key in NUMBERS)
        wrong = isinstance(value, (str, bool)) or not hasattr(value, "__float__")
        if numeric and value is not None and wrong:
            raise TypeError(f"{name}: {key} must be a number, got {value!r}")


def _hashable(value):
    if isinstance(value, (list, tuple)):
        return tuple(_hashable(v) for v in value)
    if hasattr(value, "shape") and hasattr(value, "tolist"):  # an array keyword
        return _hashable(value.tolist())
    return value


hydrostatic_tank = recorded("hydrostatic-tank", _hydrostatic_tank.hydrostatic_tank)
hydrostatic_plate = recorded("hydrostatic-plate", _hydrostatic_plate.hydrostatic_plate)
elastic_gate = recorded("elastic-gate", _elastic_gate.elastic_gate)
dam_break = recorded("dam-break", _dam_break.dam_break)
dam_break_elastic = recorded("dam-break-elastic", _dam_break.dam_break_elastic)
cantilever = recorded("cantilever", _cantilever.cantilever)
oscillating_plate = recorded("oscillating-plate", _oscillating_plate.oscillating_plate)
csm3_beam = recorded("csm3-beam", _csm3_beam.csm3_beam)
koyna_dam = recorded("koyna-dam", _koyna_dam.koyna_dam)
hanging_block = recorded("hanging-block", _hanging_block.hanging_block)

#: CLI name -> scene function.
REGISTRY = {
    "hydrostatic-tank": hydrostatic_tank,
    "hydrostatic-plate": hydrostatic_plate,
    "elastic-gate": elastic_gate,
    "dam-break": dam_break,
    "dam-break-elastic": dam_break_elastic,
    "cantilever": cantilever,
    "oscillating-plate": oscillating_plate,
    "csm3-beam": csm3_beam,
    "koyna-dam": koyna_dam,
    "hanging-block": hanging_block,
}
