"""Crack growth events inside the compiled step: at each tip, the stress ahead of it
(:func:`tip_stress`) against the Mohr-Coulomb criterion (:mod:`.fracture`); where it fails, the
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


def _mean_ahead(x, weight, stress, tip, heading, radius):
    d = x - tip
    near = (jnp.sum(d * d, axis=1) <= radius * radius) & (d @ heading >= 0)
    w = jnp.where(near, weight, 0.0)
    return jnp.sum(w[:, None, None] * stress, axis=0) / jnp.maximum(jnp.sum(w), jnp.finfo(w.dtype).tiny)


def tip_stress(model, material, topo: topology.Topology, u, tip, heading, radius):
    """The mean Cauchy stress (2, 2) [Pa] ahead of a tip: over the quadrature points within
    ``radius`` [m] of it on the side its ``heading`` points to, weighted by their weights."""
    stress = elastic.stress(model, material, topo.points, u)
    x = topology.positions(topo, topo.points)
    return _mean_ahead(x, topo.points.weight, stress, tip, heading, radius)


def grow(model, material, topo: topology.Topology, cracks: crack.Cracks, u, tol, radius, direction_radius):
    """One growth event at most per tip, the strength that of the element ahead's material
    (:func:`.fracture.strength`): whether and in which mode from :func:`tip_stress`
    within ``radius`` [m] (the stress at the tip, a small radius), the direction from it
    within ``direction_radius`` (a wider, non-local mean, as Wells & Sluys 2001 take the
    direction: one element's stress swings with the mesh's asymmetry and turns a mode-I
    crack off its line, while a wide mean for the check reaches into a bending
    specimen's compressed side and arrests it). ``u`` (P, k): patch DOFs, copied to the
    patches a cut splits off; ``tol`` [m] a small fraction of the element size. Returns
    ``(topology, cracks, u, source, grew (T,))``: ``source`` (P,) maps any other per-patch
    array the same way (``free = free[source]``)."""
    def visit(carry, i):
        topo, cracks, u, composed = carry
        x, heading = cracks.tip[i], cracks.heading[i]
        ahead = fracture.exit_point(topo.nodes, topo.triangles, x, heading, tol)
        slot, whole = _element_ahead(topo, ahead.triangle)
        strength = fracture.strength(material, topo.element_material[slot])
        points = topology.positions(topo, topo.points)
        stress = elastic.stress(model, material, topo.points, u)
        near = _mean_ahead(points, topo.points.weight, stress, x, heading, radius)
        wide = _mean_ahead(points, topo.points.weight, stress, x, heading, direction_radius)
        failure = fracture.criterion(near, strength, heading)
        direction = fracture.crack_direction(wide, strength, failure.mode, heading)
        path = fracture.exit_point(topo.nodes, topo.triangles, x, direction, tol)
        target, whole_target = _element_ahead(topo, path.triangle)
        grows = (cracks.active[i] & (failure.mode != fracture.INTACT) & ahead.found & whole & path.found
                 & whole_target)
        topo, source = topology.apply_cut(topo, target, x, path.point, grows)
        u = u[source]
        cracks = crack.grow(cracks, i, path.point, failure.mode, grows)
        return (topo, cracks, u, composed[source]), grows

    start = (topo, cracks, u, jnp.arange(u.shape[0], dtype=jnp.int32))
    (topo, cracks, u, source), grew = jax.lax.scan(visit, start, jnp.arange(cracks.tip.shape[0]))
    return topo, cracks, u, source, grew
