"""The body as the solvers see it: the model, the quadrature, the manifold elements and
the free DOFs, with the optional structures that speed the solve up."""

import equinox as eqx
from jaxtyping import Array, Float, Int

from . import coarse, elastic
from .model import SolidModel

#: a field of patch DOFs (n_patches, k): displacements [m], forces [N/m], lumped masses [kg/m]
PatchField = Float[Array, "n_patches k"]
#: element matrices (n_elements, m, m), m = 3k: a stiffness, a mass, an added mass or damping
ElementMatrices = Float[Array, "n_elements m m"]


class Discretisation(eqx.Module):
    """An NMM body's discretisation on its current cover (the scene's, or a crack's cut
    one): the static ``model``, the ``quadrature`` points of every manifold element, the
    elements' three patches (n_elements, 3), the ``free`` DOF mask (n_patches, k) (1
    free, 0 constrained), and, optionally, the coarse ``aggregates`` of the two-level
    preconditioner (:mod:`.coarse`) and the patch-pair ``pattern`` of the assembled block
    rows (:func:`.elastic.pattern`; None: products element by element)."""

    model: SolidModel = eqx.field(static=True)
    quadrature: elastic.Points
    elements: Int[Array, "n_elements 3"]
    free: PatchField
    aggregates: coarse.Aggregates | None = None
    pattern: elastic.Pattern | None = None
