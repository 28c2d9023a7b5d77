import numpy as np
import pytest
import trimesh
from numpy.testing import assert_allclose

from lightamp.core.transforms import compose, quat_from_axis_angle
from lightamp.scene import Mesh, box, cone, cylinder, load_mesh, merge, plane, sphere

PRIMITIVES = {
    "plane": lambda: plane(2.0, 3.0, subdivisions=4),
    "box": lambda: box((1.0, 2.0, 3.0)),
    "sphere": lambda: sphere(1.5, segments=24, rings=12),
    "cylinder": lambda: cylinder(0.5, 2.0, segments=20),
    "cone": lambda: cone(0.5, 1.0, segments=20),
}


def _face_normals(m: Mesh) -> np.ndarray:
    t = m.positions[m.indices].astype(np.float64)
    return np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])


@pytest.mark.parametrize("name", PRIMITIVES)
def test_primitives_wind_ccw_toward_their_normals(name):
    m = PRIMITIVES[name]()
    assert m.positions.dtype == np.float32 and m.indices.dtype == np.uint32
    vn = m.normals[m.indices].sum(axis=1)
    assert np.all(np.einsum("ij,ij->i", _face_normals(m), vn) > 0)
    assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-6)


@pytest.mark.parametrize("name", ["box", "sphere", "cylinder", "cone"])
def test_closed_primitives_enclose_the_right_volume(name):
    m = PRIMITIVES[name]()
    tm = trimesh.Trimesh(m.positions, m.indices, process=True)  # merges seams
    expected = {"box": 6.0, "sphere": 4 / 3 * np.pi * 1.5**3, "cylinder": np.pi * 0.25 * 2.0,
                "cone": np.pi * 0.25 / 3}[name]
    assert tm.volume > 0  # outward winding gives positive volume
    assert tm.volume == pytest.approx(expected, rel=0.05)


def test_plane_extent_and_normal():
    m = plane(2.0, 4.0)
    assert_allclose(m.bounds(), [[-1, 0, -2], [1, 0, 2]])
    assert_allclose(m.normals, np.tile([0, 1, 0], (4, 1)))


def test_transformed_moves_points_and_rotates_normals():
    m = box()
    mat = compose((1, 2, 3), quat_from_axis_angle((0, 1, 0), np.pi / 2), (2, 2, 2))
    t = m.transformed(mat)
    assert_allclose(t.bounds(), [[0, 1, 2], [2, 3, 4]], atol=1e-6)
    assert np.all(np.einsum("ij,ij->i", _face_normals(t), t.normals[t.indices].sum(1)) > 0)


def test_mirroring_transform_keeps_front_faces_front():
    t = sphere().transformed(np.diag([-1.0, 1.0, 1.0, 1.0]))
    assert np.all(np.einsum("ij,ij->i", _face_normals(t), t.normals[t.indices].sum(1)) > 0)


def test_merge_offsets_indices():
    a, b = box(), plane()
    m = merge([a, b])
    assert m.triangle_count == a.triangle_count + b.triangle_count
    assert_allclose(m.positions[m.indices[-1]], b.positions[b.indices[-1]])


def test_load_mesh_obj_and_gltf(tmp_path):
    src = trimesh.creation.icosphere(subdivisions=1)
    for ext in ("obj", "glb"):
        path = tmp_path / f"ico.{ext}"
        src.export(path)
        m = load_mesh(path)
        assert m.triangle_count == len(src.faces)
        assert_allclose(np.linalg.norm(m.positions, axis=1), 1.0, atol=1e-5)


def test_bad_input_names_the_field(tmp_path):
    with pytest.raises(ValueError, match="radius"):
        sphere(-1)
    with pytest.raises(ValueError, match="size.y"):
        box((1, 0, 1))
    with pytest.raises(ValueError, match="indices"):
        Mesh(np.zeros((3, 3)), np.zeros((3, 3)), [[0, 1, 5]])
    with pytest.raises(ValueError, match="positions must be finite"):
        Mesh([[np.nan, 0, 0]] * 3, np.zeros((3, 3)), [[0, 1, 2]])
    bad = tmp_path / "bad.obj"
    bad.write_text("this is not an obj file\n")
    with pytest.raises(ValueError, match="bad.obj"):
        load_mesh(bad)


def test_a_trimesh_mesh_without_normals_converts_without_a_traceback(caplog):
    """Its normals are computed (by trimesh's loop without scipy): unit, outward on a box,
    and no warning with a traceback reaches the user."""
    import logging

    import trimesh

    from lightamp.scene.geometry import from_trimesh

    box = trimesh.creation.box((2.0, 2.0, 2.0))
    bare = trimesh.Trimesh(np.asarray(box.vertices), np.asarray(box.faces), process=False)
    with caplog.at_level(logging.WARNING):
        mesh = from_trimesh(bare)
    assert not [r for r in caplog.records if r.name.startswith("trimesh")], caplog.text
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)
    assert np.all(np.einsum("ij,ij->i", mesh.normals, mesh.positions) > 0)   # outward
