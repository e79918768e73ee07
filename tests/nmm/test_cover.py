"""NMM covers (:mod:`jaxfsi.nmm.cover`): a non-conforming cover integrates the body exactly,
its holes and cracks cut it (a crack across in two, a tip's patch whole), the thickness
behind a boundary point, the bridges of a clipped concave body not taken for boundary, bad
geometry refused."""

import numpy as np
import pytest
from helpers import L_SHAPE

from jaxfsi.nmm import cover, geometry
from jaxfsi.scene import rectangle


def test_non_conforming_cover_integrates_the_body_exactly():
    body = np.array([[0.03, 0.02], [0.97, 0.11], [0.81, 0.63], [0.44, 0.35], [0.12, 0.71]])
    hole = np.array([[0.3, 0.2], [0.4, 0.2], [0.4, 0.27], [0.3, 0.27]])
    mesh = cover.structured_mesh((0, 0), (1, 1), 0.09, origin=(-0.013, 0.021))
    c = cover.build_cover(mesh, body, holes=[hole])
    x, w, _ = c.quadrature(2)
    exact = geometry.moments(body[::-1] if geometry.signed_area(body) < 0 else body) - geometry.moments(hole)
    basis = np.stack([np.ones(len(x)), x[:, 0], x[:, 1], x[:, 0] ** 2, x[:, 0] * x[:, 1], x[:, 1] ** 2])
    np.testing.assert_allclose(basis @ w, exact, rtol=1e-12, atol=1e-15)
    # Every physical patch's node is a mesh node whose star meets the body.
    assert len(np.unique(c.patch_node)) == c.n_patches


def _components(c):
    """Connected groups of manifold elements through shared physical patches."""
    parent = list(range(c.n_patches))

    def find(i):
        while parent[i] != i:
            i = parent[i]
        return i

    for e in c.element_patches:
        for p in e[1:]:
            parent[find(p)] = find(e[0])
    return len({find(p) for p in range(c.n_patches)})


def test_a_crack_across_the_body_cuts_it_in_two_and_a_tip_patch_stays_whole():
    mesh = cover.structured_mesh((0, 0), (1, 1), 0.1)
    square = rectangle(0, 0, 1, 1)
    whole = cover.build_cover(mesh, square)
    assert whole.n_patches == len(mesh.nodes) and _components(whole) == 1
    through = cover.build_cover(mesh, square, cracks=[np.array([[-0.1, 0.55], [1.1, 0.55]])])
    assert _components(through) == 2
    # Nodes of the rows y = 0.5 and 0.6 each get a second patch (their stars are cut).
    assert through.n_patches == len(mesh.nodes) + 22
    np.testing.assert_allclose(through.element_area().sum(), 1.0, rtol=1e-14)
    edge = cover.build_cover(mesh, square, cracks=[np.array([[-0.1, 0.55], [0.43, 0.55]])])
    assert _components(edge) == 1
    # The tip at x = 0.43 is inside the triangle (0.4, 0.5), (0.5, 0.6), (0.4, 0.6): its nodes
    # keep one patch each (so do the nodes beyond); the cut nodes behind the tip get two.
    count = np.bincount(edge.patch_node, minlength=len(mesh.nodes))
    node_x, node_y = mesh.nodes[:, 0], mesh.nodes[:, 1]
    row = np.isclose(node_y, 0.5) | np.isclose(node_y, 0.6)
    assert np.all(count[row & (node_x < 0.35)] == 2)
    assert np.all(count[row & (node_x > 0.35)] == 1)


def test_thickness_behind_a_boundary_point_is_the_distance_to_the_far_face():
    # The L-shape on a cover that does not follow it, with a crack along y = 0.5 from x = 1.3
    # on: rays from the boundary inwards stop at the far face, the hole's or the crack's.
    mesh = cover.structured_mesh((0, 0), (2, 2), 0.13, origin=(-0.04, 0.03))
    hole = np.array([[0.2, 1.2], [0.6, 1.2], [0.6, 1.6], [0.2, 1.6]])
    c = cover.build_cover(mesh, L_SHAPE, holes=[hole], cracks=[np.array([[1.3, 0.5], [2.1, 0.5]])])
    points = np.array([[0.5, 0.0], [1.5, 0.0], [0.0, 1.4], [0.0, 0.8], [1.5, 1.0], [0.5, 2.0]])
    up, right, down = np.array([0.0, 1.0]), np.array([1.0, 0.0]), np.array([0.0, -1.0])
    directions = np.stack([up, up, right, right, down, down])
    np.testing.assert_allclose(c.thickness(points, directions), [1.2, 0.5, 0.2, 2.0, 0.5, 0.4],
                               rtol=1e-9)
    assert np.isinf(c.thickness(np.array([[0.5, 0.0]]), np.array([[0.0, -1.0]])))[0]  # leaves at once


def test_a_concave_body_cut_by_the_cells_leaves_no_bridge_taken_for_boundary():
    # The U-shaped tank (0.48 m inside, 0.1 m walls) on a 0.05 m cover: its inner wall x = 0.48
    # cuts cells off their lines, and clipping the concave body to a triangle leaves zero-area
    # spikes along the triangle's diagonal and edges. Points on them lie in the water.
    width, height, wall = 0.48, 0.5, 0.1
    body = np.array([[-wall, -wall], [width + wall, -wall], [width + wall, height], [width, height],
                     [width, 0.0], [0.0, 0.0], [0.0, height], [-wall, height]])
    mesh = cover.structured_mesh((-wall, -wall), (width + wall, height), 0.05, origin=(-wall, -wall))
    c = cover.build_cover(mesh, body)
    on_spikes = np.array([[0.46, 0.06], [0.45, 0.15]])
    on_faces = np.array([[0.48, 0.2], [0.0, 0.3], [0.2, 0.0], [0.2, -0.1]])
    assert not np.any(c.contains(on_spikes)) and np.all(c.contains(on_faces))
    edges = c.boundary_edges()  # the body's perimeter, every face once
    perimeter = np.sum(np.linalg.norm(np.diff(np.vstack([body, body[:1]]), axis=0), axis=1))
    np.testing.assert_allclose(np.sum(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1)), perimeter,
                               rtol=1e-12)


def test_material_edges_drop_the_parts_an_edge_runs_back_over():
    spike = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 0.0]])  # back along y = 0 to x = 1
    edges = geometry.material_edges([spike])
    np.testing.assert_allclose(edges, [[[1.0, 0.0], [2.0, 0.0]], [[2.0, 0.0], [2.0, 1.0]],
                                       [[2.0, 1.0], [1.0, 0.0]]], atol=1e-15)


def test_bad_geometry_is_refused_before_any_compute():
    nodes = np.array([[0, 0], [1, 0], [0, 1], [2, 0]], float)
    with pytest.raises(ValueError, match="degenerate"):
        cover.Mesh(nodes, np.array([[0, 1, 3]]))
    with pytest.raises(ValueError, match="inverted"):
        cover.Mesh(nodes, np.array([[0, 2, 1]]))
    mesh = cover.structured_mesh((0, 0), (1, 1), 0.25)
    with pytest.raises(ValueError, match="self-intersecting"):
        cover.build_cover(mesh, np.array([[0.1, 0.1], [0.9, 0.9], [0.9, 0.1], [0.1, 0.9]]))
    with pytest.raises(ValueError, match="does not cover"):
        cover.build_cover(mesh, rectangle(0.5, 0.5, 1.5, 0.9))
    with pytest.raises(ValueError, match="mesh_size"):
        cover.structured_mesh((0, 0), (1, 1), -0.1)
