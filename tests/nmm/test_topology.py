"""The cover's topology as arrays (:mod:`jaxfsi.nmm.topology`): a triangle cut in two inside
the compiled step, each piece's quadrature integrating 1, x, y, x^2, xy, y^2 exactly
(against the host's Green's-theorem moments of the clipped polygons), through vertices and
edges as well as across; the stars and the cuts made in the step give the host's cracked
cover."""

import jax
import numpy as np
import pytest

from jaxfsi.nmm import geometry, topology

TRI = np.array([[0.0, 0.0], [2.0, 0.0], [0.5, 1.5]])


def _moments_by_quadrature(sub):
    x, w = topology.sub_triangle_points(sub, 2)
    x, w = np.asarray(x).reshape(-1, 2), np.asarray(w).reshape(-1)
    basis = np.stack([np.ones(len(x)), x[:, 0], x[:, 1], x[:, 0] ** 2, x[:, 0] * x[:, 1], x[:, 1] ** 2])
    return basis @ w


@pytest.mark.parametrize("p, q", [((0.0, 0.5), (1.5, 0.5)),     # across two edges
                                  ((1.0, -0.2), (1.0, 2.0)),     # across, through the base
                                  ((0.0, 0.0), (1.25, 0.75)),    # from a vertex to the far edge
                                  ((-1.0, 0.3), (3.0, 0.35))])   # nearly along the base
def test_the_two_pieces_integrate_like_the_clipped_polygons(p, q):
    p, q = np.asarray(p), np.asarray(q)
    pieces = jax.jit(topology.split_triangle)(TRI, p, q)
    d = q - p
    left = np.array([-d[1], d[0]])
    for k, normal in enumerate((left, -left)):
        exact = geometry.moments(geometry.clip_halfplane(TRI, p, normal))
        got = _moments_by_quadrature(pieces[k])
        np.testing.assert_allclose(got, exact, rtol=1e-12, atol=1e-12)
    # the pieces make up the triangle, and each lies on its own side of the line
    total = sum(_moments_by_quadrature(pieces[k]) for k in range(2))
    np.testing.assert_allclose(total, geometry.moments(TRI), rtol=1e-12, atol=1e-12)
    side = (np.asarray(pieces).reshape(2, -1, 2) - p) @ left
    assert np.all(side[0] >= -1e-12) and np.all(side[1] <= 1e-12)


def test_a_line_missing_the_triangle_leaves_it_whole_on_one_side():
    # above: TRI is right of it
    pieces = topology.split_triangle(TRI, np.array([0.0, 3.0]), np.array([1.0, 3.0]))
    np.testing.assert_allclose(_moments_by_quadrature(pieces[0]), 0.0, atol=1e-14)
    np.testing.assert_allclose(_moments_by_quadrature(pieces[1]), geometry.moments(TRI), rtol=1e-12)


def test_star_components_split_the_patches_a_crack_crosses_like_the_host_cover():
    """A crack into a 4 x 2 strip at y = 0.5, its tip inside a triangle (which stays whole):
    with the triangles the host cuts cut in the step by the same line, the pieces of every
    node's star, labelled in the step, give each node as many physical patches as the
    host's cover builder (union-find over its pieces) finds — two where the crack crosses
    the whole star, one at the tip's nodes."""
    from jaxfsi.nmm import cover

    mesh = cover.structured_mesh((0.0, 0.0), (4.0, 2.0), 1.0)
    strip = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]])
    line = np.array([[-0.5, 0.5], [1.8, 0.5]])
    host = cover.build_cover(mesh, strip, cracks=[line])
    triangles, counts = np.unique(host.element_triangle, return_counts=True)
    crossed = set(triangles[counts > 1].tolist())
    assert len(crossed) == 3
    element_triangle, element_piece = [], []
    for t in range(len(mesh.triangles)):
        for piece in ((0, 1) if t in crossed else (-1,)):
            element_triangle.append(t)
            element_piece.append(piece)
    element_line = np.broadcast_to(line, (len(element_triangle), 2, 2))
    args = (jnp_(mesh.nodes), jnp_(mesh.triangles), jnp_(element_triangle), jnp_(element_line),
            jnp_(element_piece))
    components = jax.jit(topology.star_components, static_argnums=6)
    split = 0
    for node in range(len(mesh.nodes)):
        members, label, fits = components(node, *args, 16)
        assert bool(fits)
        found = len(set(np.asarray(label)[np.asarray(members) >= 0].tolist()))
        assert found == int(np.sum(host.patch_node == node)), (node, mesh.nodes[node])
        split += found == 2
    assert split == 3  # (0, 0), (0, 1), (1, 1); the tip's (1, 0) and (2, *) stay whole


def jnp_(a):
    return jax.numpy.asarray(np.asarray(a))


def test_cuts_made_in_the_step_rebuild_the_hosts_cracked_cover():
    """The strip cut in the step, triangle by triangle along the crack, has the host's
    cracked cover: the same patches (the same partition of element corners, up to their
    numbering), the same pieces' integrals, and each new patch's DOFs start from the patch
    it split from."""
    from jaxfsi.nmm import cover, topology

    mesh = cover.structured_mesh((0.0, 0.0), (4.0, 2.0), 1.0)
    strip = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]])
    line = np.array([[-0.5, 0.5], [1.8, 0.5]])
    host = cover.build_cover(mesh, strip, cracks=[line])
    topo = topology.from_cover(cover.build_cover(mesh, strip), 2, spare_elements=4, spare_patches=4)
    triangles, counts = np.unique(host.element_triangle, return_counts=True)
    step = jax.jit(topology.apply_cut)
    for t in triangles[counts > 1]:
        e = int(np.nonzero(np.asarray(topo.element_triangle) == t)[0][0])
        topo, source = step(topo, e, jnp_(line[0]), jnp_(line[1]))
        source, node_of = np.asarray(source), np.asarray(topo.patch_node)
        new = np.nonzero(source != np.arange(len(source)))[0]
        assert np.all(node_of[new] == node_of[source[new]])  # a split copies its own node's patch
    assert not bool(topo.overflow) and not bool(topo.unsupported)
    assert int(topo.n_patches) == host.n_patches and int(topo.n_elements) == host.n_elements

    def corners_by_piece(tri_of, patches, centroid_side):
        out = {}
        for e in range(len(tri_of)):
            for k in range(3):
                out[(int(tri_of[e]), bool(centroid_side[e]), k)] = int(patches[e, k])
        return out

    def side(x_of_element):
        return geometry.cross(line[1] - line[0], x_of_element - line[0]) > 0

    hx, hw, he = host.quadrature(2)
    host_c = np.array([np.sum(hx[he == e] * hw[he == e, None], axis=0) / np.sum(hw[he == e])
                       for e in range(host.n_elements)])
    n = int(topo.n_elements)
    slot = np.asarray(topo.points.element)
    first = np.asarray(topo.nodes)[np.asarray(topo.triangles)[np.asarray(topo.element_triangle)[slot], 0]]
    x, w = np.asarray(topo.points.rel[:, 0]) + first, np.asarray(topo.points.weight)
    mine_c = np.array([np.sum(x[slot == e] * w[slot == e, None], axis=0) / np.sum(w[slot == e])
                       for e in range(n)])
    a = corners_by_piece(host.element_triangle, host.element_patches, side(host_c))
    b = corners_by_piece(np.asarray(topo.element_triangle)[:n], np.asarray(topo.element_patches)[:n],
                         side(mine_c))
    assert a.keys() == b.keys()
    pairs = {(a[key], b[key]) for key in a}
    assert len(pairs) == host.n_patches  # a bijection of patch numbers
    # each piece's area as the host's
    for e in range(n):
        key_host = [h for h in range(host.n_elements) if host.element_triangle[h] == topo.element_triangle[e]
                    and side(host_c[h]) == side(mine_c[e])]
        assert len(key_host) == 1
        assert np.sum(w[slot == e]) == pytest.approx(host.element_area()[key_host[0]], rel=1e-12)
