"""Built-in scenes: each is a function returning a :class:`jaxfsi.Scene` (a fluid, a solid,
or both and their interface); its keywords are its options."""

from .cantilever import cantilever as cantilever
from .csm3_beam import csm3_beam as csm3_beam
from .dam_break import dam_break as dam_break
from .dam_break import dam_break_elastic as dam_break_elastic
from .elastic_gate import elastic_gate as elastic_gate
from .hanging_block import hanging_block as hanging_block
from .hydrostatic_plate import hydrostatic_plate as hydrostatic_plate
from .hydrostatic_tank import hydrostatic_tank as hydrostatic_tank
from .koyna_dam import koyna_dam as koyna_dam
from .oscillating_plate import oscillating_plate as oscillating_plate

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
