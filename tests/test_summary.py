"""What a run reports (:mod:`jaxfsi.summary`): the count of fluid particles inside a
solid, under its wetted faces only."""

import numpy as np


def test_solid_intrusions_counts_a_particle_under_a_wetted_face_not_one_over_an_unwetted_edge():
    # a plate 0.1 m thick, its two side faces wetted (virtual particles every 0.05 m), its
    # top not: inside it under a face counts; over the top, past the faces' ends, and in
    # front of a face do not
    from types import SimpleNamespace

    from jaxfsi import summary

    dx = 0.05
    y = np.arange(0.5 * dx, 1.0, dx)
    wall_x = np.concatenate([np.stack([0.0 * y, y], 1), np.stack([0.0 * y + 0.1, y], 1)])
    normal = np.concatenate([np.tile([-1.0, 0.0], (len(y), 1)), np.tile([1.0, 0.0], (len(y), 1))])
    boundary = (wall_x, normal, np.zeros(len(wall_x)), np.full(len(wall_x), dx))
    structure = SimpleNamespace(kernel=SimpleNamespace(support=2.0), h=0.065, dx=dx)
    scene = SimpleNamespace(fluid=SimpleNamespace(structure=structure))

    def count(*points):
        x = np.array(points, float)
        frames = [(0.0, x, None, np.ones(len(x), bool))]
        return summary.solid_intrusions(scene, frames, [(0.0, None, boundary)])

    assert count((0.03, 0.5)) == 1  # inside, under the left face
    assert count((0.05, 1.02), (-0.03, 0.5), (0.13, 0.3)) == 0  # over the top; in front of either face
    assert count((0.03, 0.5), (0.07, 0.21), (0.05, 1.02)) == 2
