"""The ParaView files (``--vtk``): every frame's fluid, boundary, solid and crack files
read back by meshio and by VTK's own XML reader with the expected point and cell counts
and fields, equal to the saved frames; ``run.pvd`` lists them with the frames' times."""

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

import jaxfsi

vtk = pytest.importorskip("vtk")  # the test extra
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402


def _vtk_read(path):
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def _series(out):
    root = ET.parse(out / "run.pvd").getroot()
    return [(float(d.get("timestep")), d.get("name"), out / d.get("file")) for d in root.iter("DataSet")]


@pytest.fixture(scope="module")
def gate_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("gate")
    scene = jaxfsi.scenes.elastic_gate(dx=0.01)
    jaxfsi.simulate(scene, n_steps=2 * scene.save_every, progress=False, out=out, vtk=True)
    return scene, out


def test_the_series_lists_every_frame_of_every_part_with_its_time(gate_run):
    scene, out = gate_run
    frames = jaxfsi.load(out).frames
    entries = _series(out)
    assert len(entries) == 3 * len(frames["t"])  # fluid, boundary, solid at each frame
    assert sorted({t for t, _, _ in entries}) == pytest.approx(sorted(frames["t"]))
    assert all(path.exists() for _, _, path in entries)


def test_vtk_reads_the_particles_and_the_solid_with_their_fields(gate_run):
    scene, out = gate_run
    frames = jaxfsi.load(out).frames
    last = {name: path for t, name, path in _series(out) if t == frames["t"][-1]}
    fluid = _vtk_read(last["fluid"])
    assert fluid.GetNumberOfPoints() == scene.n_fluid == fluid.GetNumberOfCells()
    points = vtk_to_numpy(fluid.GetPoints().GetData())
    np.testing.assert_allclose(points[:, :2], frames["fluid_x"][-1])
    np.testing.assert_allclose(vtk_to_numpy(fluid.GetPointData().GetArray("pressure")), frames["fluid_p"][-1])
    assert fluid.GetPointData().GetArray("velocity").GetNumberOfComponents() == 3
    boundary = _vtk_read(last["boundary"])
    virtual = vtk_to_numpy(boundary.GetPointData().GetArray("virtual"))
    assert boundary.GetNumberOfPoints() == scene.fluid.structure.n_wall
    assert virtual.sum() == scene.interface.n_virtual
    solid = _vtk_read(last["solid"])
    n_elements = scene.solid.cover.n_elements
    assert solid.GetNumberOfCells() == n_elements
    von_mises = vtk_to_numpy(solid.GetCellData().GetArray("von_mises"))
    assert sorted(von_mises) == pytest.approx(sorted(frames["solid_von_mises"][-1]))
    u = vtk_to_numpy(solid.GetPointData().GetArray("displacement"))[:, :2]
    moved = vtk_to_numpy(solid.GetPoints().GetData())[:, :2]
    np.testing.assert_allclose(moved - u, meshio.read(last["solid"]).points[:, :2] - u)
    assert np.max(np.abs(u)) > 0  # the gate has moved


def test_meshio_reads_a_cracking_solid_with_its_crack(tmp_path):
    scene = jaxfsi.scenes.hanging_block()
    jaxfsi.simulate(scene, n_steps=scene.save_every, progress=False, out=tmp_path, vtk=True)
    frames = jaxfsi.load(tmp_path).frames
    crack = meshio.read(tmp_path / "vtk" / "crack_00001.vtu")
    used = frames["crack_points_used"][-1]
    n_segments = int(np.sum(frames["crack_owner"][-1] >= 0))
    assert len(crack.cells_dict["vertex"]) == used.sum() and len(crack.cells_dict["line"]) == n_segments > 0
    sxx = frames["crack_points_stress"][-1][used, 0]
    np.testing.assert_allclose(crack.point_data["sigma_xx"][:used.sum()], sxx)
    reader = _vtk_read(tmp_path / "vtk" / "crack_00001.vtu")
    assert reader.GetNumberOfCells() == used.sum() + n_segments
