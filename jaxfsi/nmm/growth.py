"""Crack growth events inside the compiled step: at each tip, the stress of the manifold
element ahead against the Mohr-Coulomb criterion (:mod:`.fracture`); where it fails, the
tip crosses that element to its far edge (:func:`.fracture.exit_point`), the element is
cut and the patches it separates split (:func:`.topology.apply_cut`), and the crack gets
the segment (:func:`.crack.grow`). Tips are visited in order (deterministic); one event a
tip a call.
"""

import jax
import jax.numpy as jnp

from . import crack, elastic, fracture, topology


def _element_ahead(topo: topology.Topology, triangle):
    """The whole element slot of ``triangle`` (found: a whole one exists)."""
    match = (topo.element_triangle == triangle) & (topo.element_piece == topology.WHOLE)
    return jnp.argmax(match), jnp.any(match)


def element_stress(model, material, topo: topology.Topology, u, element):
    """The area-weighted mean Cauchy stress (2, 2) [Pa] of one element slot."""
    P = jax.tree.map(lambda a: jax.lax.dynamic_slice_in_dim(a, element * topo.per_slot, topo.per_slot),
                     topo.points)
    s = elastic.stress(model, material, P, u)
    w = P.weight
    return jnp.sum(w[:, None, None] * s, axis=0) / jnp.maximum(jnp.sum(w), jnp.finfo(w.dtype).tiny)


def grow(model, material, strength: fracture.Strength, topo: topology.Topology, cracks: crack.Cracks, u,
         tol):
    """One growth event at most per tip. ``u`` (P, k): patch DOFs, copied to the patches a
    cut splits off; ``tol`` [m] a small fraction of the element size. Returns
    ``(topology, cracks, u, grew (T,))``."""
    def visit(carry, i):
        topo, cracks, u = carry
        x, heading = cracks.tip[i], cracks.heading[i]
        ahead = fracture.exit_point(topo.nodes, topo.triangles, x, heading, tol)
        element, whole = _element_ahead(topo, ahead.triangle)
        stress = element_stress(model, material, topo, u, element)
        failure = fracture.criterion(stress, strength, heading)
        path = fracture.exit_point(topo.nodes, topo.triangles, x, failure.direction, tol)
        target, whole_target = _element_ahead(topo, path.triangle)
        grows = (cracks.active[i] & (failure.mode != fracture.INTACT) & ahead.found & whole & path.found
                 & whole_target)
        topo, source = topology.apply_cut(topo, target, x, path.point, grows)
        u = u[source]
        cracks = crack.grow(cracks, i, path.point, failure.mode, grows)
        return (topo, cracks, u), grows

    (topo, cracks, u), grew = jax.lax.scan(visit, (topo, cracks, u), jnp.arange(cracks.tip.shape[0]))
    return topo, cracks, u, grew
