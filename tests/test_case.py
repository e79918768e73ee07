"""Case files (``jaxfsi run case.toml``, :mod:`jaxfsi.io.case`): a built-in scene's own case
file (``jaxfsi show SCENE --case``) runs to the summary its command gives, a scene built
from polygons runs, and a malformed case (an unknown key, a wrong type, a polygon that
crosses itself) is refused naming the key and its line, with nothing computed."""

import json

import pytest

from jaxfsi import cli

WATER_COLUMN = """\
t_end = 0.01
probes = ["p:bottom=0.1,0.01"]

[fluid_scene]
name = "column"
dx = 0.02
lower = [-0.1, -0.1]
upper = [0.5, 0.5]
v_ref = 1.5
t_end = 1.0
fluid = [[[0.0, 0.0], [0.2, 0.0], [0.2, 0.1], [0.0, 0.1]]]
walls = [[[0.0, 0.4], [0.0, 0.0], [0.4, 0.0], [0.4, 0.4]]]

[fluid_scene.params]
c0 = 15.0
"""


def _summary(out):
    return json.loads((out / "summary.json").read_text())


def test_a_scenes_own_case_file_runs_to_the_summary_of_its_command(tmp_path, capsys):
    assert cli.main(["show", "dam-break", "--case"]) == 0
    text = capsys.readouterr().out.replace("# dx =   (computed from the others)", "dx = 0.05")
    case = tmp_path / "dam.toml"
    case.write_text(text.replace('scene = "dam-break"', 'scene = "dam-break"\nt_end = 0.05'))
    args = ["--out", str(tmp_path / "case"), "--no-progress", "--x64"]
    assert cli.main(["run", str(case), *args]) == 0
    assert cli.main(["run", "dam-break", "--dx", "0.05", "--t-end", "0.05", "--out",
                     str(tmp_path / "command"), "--no-progress", "--x64"]) == 0
    by_case, by_command = _summary(tmp_path / "case"), _summary(tmp_path / "command")
    assert by_case["metrics"] == by_command["metrics"] and by_case["series"] == by_command["series"]
    assert by_case["run"]["options"] == by_command["run"]["options"]


def test_a_fluid_scene_from_polygons_runs_with_its_probe(tmp_path):
    case = tmp_path / "column.toml"
    case.write_text(WATER_COLUMN)
    assert cli.main(["run", str(case), "--out", str(tmp_path), "--no-progress", "--x64"]) == 0
    s = _summary(tmp_path)
    assert s["scene"] == "column" and s["n_fluid"] == 10 * 5 and s["t_end_s"] == pytest.approx(0.01)
    assert (tmp_path / "probes.csv").exists()


@pytest.mark.parametrize("edit, message", [
    (("c0 = 15.0", "c0 = 15.0\nc00 = 1.0"), r"line 16: fluid_scene.params.c00: unknown parameter"),
    (("dx = 0.02", "dx = \"fine\""), r"line 6: fluid_scene.dx: must be a number"),
    (("[0.2, 0.1], [0.0, 0.1]]]", "[0.0, 0.1], [0.2, 0.1]]]"),
     r"line 11: fluid_scene.fluid: the polygon intersects"),
    (("t_end = 0.01", "t_end = 0.01\nsteps = 3"), r"line 2: steps: unknown key"),
    (("[fluid_scene]", "[fluid_scene]\nwidth = 1"), r"line 5: fluid_scene.width: unknown key"),
])
def test_a_malformed_case_is_refused_naming_the_key_and_line(tmp_path, edit, message):
    case = tmp_path / "bad.toml"
    case.write_text(WATER_COLUMN.replace(*edit, 1))
    with pytest.raises(SystemExit, match=message):
        cli.main(["run", str(case), "--out", str(tmp_path / "out"), "--no-progress"])
    assert not (tmp_path / "out" / "summary.json").exists()  # nothing computed


def test_a_built_in_case_with_an_unknown_option_names_it(tmp_path):
    case = tmp_path / "bad.toml"
    case.write_text('scene = "dam-break"\n\n[options]\ndepht = 0.3\n')
    with pytest.raises(SystemExit, match=r"line 4: options.depht: not an option of dam-break"):
        cli.main(["run", str(case), "--out", str(tmp_path)])


def test_a_key_inside_a_table_is_named_at_its_own_line(tmp_path):
    case = tmp_path / "bad.toml"
    case.write_text(WATER_COLUMN.replace("t_end = 1.0", "t_end = -1.0"))
    with pytest.raises(SystemExit, match=r"line 10: fluid_scene.t_end: must be positive"):
        cli.main(["run", str(case), "--out", str(tmp_path)])


PLATE = """\
t_end = 0.005
precision = "float64"
probes = ["u:mid=0.5,-0.025", "s:root=0.05,-0.025"]

[fluid_scene]
name = "water-on-a-plate"
dx = 0.1
lower = [-0.4, -0.45]
upper = [1.4, 1.6]
v_ref = 3.1
t_end = 0.5
fluid = [[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]]
walls = [[[0.0, 1.2], [0.0, 0.0]], [[1.0, 0.0], [1.0, 1.2]]]

[fluid_scene.params]
c0 = 31.3

[fluid_scene.solid]
name = "plate"
body = [[0.0, -0.05], [1.0, -0.05], [1.0, 0.0], [0.0, 0.0]]
mesh_size = 0.025
fixed = [[[0.0, -0.05], [0.0, 0.0]], [[1.0, -0.05], [1.0, 0.0]]]
wetted = [[[0.0, 0.0], [1.0, 0.0]]]

[fluid_scene.solid.material]
E = 67.5e9
nu = 0.3
rho = 2700.0

[[fluid_scene.solid.loads]]
from = [1.0, -0.05]
to = [0.0, -0.05]
traction = [0.0, 2000.0]
"""


def test_a_coupled_scene_from_a_case_file_is_the_scene_built_in_python(tmp_path):
    """The water on an aluminium plate (docs/scenes.md's), clamped at both ends, a traction
    on its underside: the case file's run records, to the bit, what the scene made with
    make_solid_scene and make_scene records; the plate weighs what the fluid's gravity says."""
    import numpy as np

    import jaxfsi
    from jaxfsi.nmm import cover, dynamics
    from jaxfsi.nmm import scene as nmm_scene

    case = tmp_path / "plate.toml"
    case.write_text(PLATE)
    assert cli.main(["run", str(case), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    run = jaxfsi.load(tmp_path / "out")

    body = cover.build_cover(cover.structured_mesh((0.0, -0.05), (1.0, 0.0), 0.025, origin=(0.0, -0.05)),
                             jaxfsi.rectangle(0.0, -0.05, 1.0, 0.0))
    model = jaxfsi.SolidModel(order=1, plane="strain")
    clamped = np.zeros((body.n_patches, model.dofs_per_patch), bool)
    for x in (0.0, 1.0):
        clamped[nmm_scene.patches_on(body, (x, -0.05), (x, 0.0))] = True
    under = nmm_scene.edge_load(body, (1.0, -0.05), (0.0, -0.05),
                                lambda s: np.stack([0 * s, 2000 + 0 * s], 1))
    plate = jaxfsi.make_solid_scene("plate", cover=body, model=model, fixed=clamped, loads=[under],
                                    material=jaxfsi.Material(E=67.5e9, nu=0.3, rho=2700.0),
                                    scheme=dynamics.dissipative(0.6), options=dynamics.SolverOptions())
    scene = jaxfsi.make_scene(
        "water-on-a-plate", dx=0.1, fluid=[jaxfsi.rectangle(0.0, 0.0, 1.0, 1.0)],
        walls=[np.array([[0.0, 1.2], [0.0, 0.0]]), np.array([[1.0, 0.0], [1.0, 1.2]])],
        lower=(-0.4, -0.45), upper=(1.4, 1.6), params=jaxfsi.Params(c0=31.3), v_ref=3.1, t_end=0.5,
        solid=plate, wetted=[np.array([[0.0, 0.0], [1.0, 0.0]])])
    scene = jaxfsi.probes.added(scene, ["u:mid=0.5,-0.025", "s:root=0.05,-0.025"])
    by_hand = jaxfsi.simulate(scene, t_end=0.005, progress=False)
    assert np.array_equal(by_hand.records["mid"], run.records["mid"])
    assert np.array_equal(by_hand.records["root_stress"], run.records["root_stress"])
    assert np.max(np.abs(run.records["mid"][:, 1])) > 0
    assert run.summary["n_patches"] == by_hand.summary["n_patches"]


@pytest.mark.parametrize("edit, message", [
    (("rho = 2700.0", "rho = 2700.0\nYoung = 1.0"),
     r"line 29: fluid_scene.solid.material.Young: unknown key"),
    (("mesh_size = 0.025\n", ""), r"line 18: fluid_scene.solid: mesh_size is missing"),
    (("[[1.0, -0.05], [1.0, 0.0]]]", "[[1.01, -0.05], [1.01, 0.0]]]"), r"the support .* holds no patch"),
    (("traction = [0.0, 2000.0]", "traction = [0.0]"), r"fluid_scene.solid.loads.traction: must be \[x, y\]"),
])
def test_a_malformed_solid_is_refused_naming_the_key(tmp_path, edit, message):
    case = tmp_path / "bad.toml"
    case.write_text(PLATE.replace(*edit, 1))
    with pytest.raises(SystemExit, match=message):
        cli.main(["run", str(case), "--out", str(tmp_path / "out"), "--no-progress"])
    assert not (tmp_path / "out" / "summary.json").exists()
