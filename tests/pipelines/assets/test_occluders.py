"""Occluder pool tests: procedural objects, file round trip, errors, MuJoCo rendering.

No network: registry loaders are exercised on tiny in-memory wheels; the real pool
(built by `make assets`) is checked only if it is already on disk.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import zipfile

import mujoco
import numpy as np
import pytest

from pipelines import make_assets
from pipelines.assets import occluder as occluders
from pipelines.assets import wheel_objects
from pipelines.assets.occluder import Occluder, OccluderPoolError
from pipelines.assets.pool import load_pool, pool_hash, write_pool
from pipelines.assets.procedural_objects import build_procedural
from pipelines.config import SweepConfig
from pipelines.occluder_pool import build_pool
from pipelines.resolved import objects_dir
from pipelines.sim.scene import compile_occluder

SOURCES = {"pybullet": {"version": "3.2.7", "license": "zlib", "wheel_sha256": "0" * 64}}
REAL_POOL = objects_dir(SweepConfig())  # where `make assets` builds it


@pytest.fixture(scope="module")
def procedural() -> list[Occluder]:
    return build_procedural(np.random.default_rng(0))


def render(occluder: Occluder) -> np.ndarray:
    """120x160 RGB image of the occluder alone, seen from a free camera."""
    model = compile_occluder(occluder)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = 0.0
    camera.distance = 2.0 * occluder.size_m
    camera.azimuth, camera.elevation = 120.0, -20.0
    with mujoco.Renderer(model, 120, 160) as renderer:
        renderer.update_scene(data, camera)
        return renderer.render()


# --- procedural objects ------------------------------------------------------------

def test_procedural_is_deterministic_for_a_seed(procedural):
    assert build_procedural(np.random.default_rng(0)) == procedural


def test_procedural_differs_for_another_seed(procedural):
    other = build_procedural(np.random.default_rng(1))
    assert [o.object_id for o in other] == [o.object_id for o in procedural]
    assert [o.size_m for o in other] != [o.size_m for o in procedural]
    assert other != procedural


def test_procedural_covers_the_required_kinds(procedural):
    kinds = {o.kind for o in procedural}
    assert {"box", "cylinder", "sphere", "capsule", "monitor", "plant", "sign", "lamp",
            "book_stack", "bottle", "spoon", "umbrella"} <= kinds
    assert len(procedural) >= 30
    ids = [o.object_id for o in procedural]
    assert len(set(ids)) == len(ids)
    assert all(re.fullmatch(r"proc-[a-z0-9-]+-\d\d", i) for i in ids)
    assert any(len(o.parts) > 1 for o in procedural)   # composites keep their colours apart


def test_procedural_geometry_is_valid_centred_and_plausibly_sized(procedural):
    for occ in procedural:
        assert occ.source == "procedural" and occ.license == occluders.PROCEDURAL_LICENSE
        assert 0.05 <= occ.size_m <= 2.0, occ.object_id
        vert = np.concatenate([p.vert for p in occ.parts])
        lo, hi = vert.min(axis=0), vert.max(axis=0)
        assert np.allclose((lo + hi) / 2, 0.0, atol=1e-4 * occ.size_m), occ.object_id
        assert abs(float((hi - lo).max()) - occ.size_m) < 1e-3, occ.object_id
        for part in occ.parts:
            assert part.vert.dtype == np.float32 and part.vert.ndim == 2 and part.vert.shape[1] == 3
            assert part.face.dtype == np.int32 and part.face.shape[1] == 3 and len(part.face) > 0
            assert part.face.min() >= 0 and part.face.max() < len(part.vert)
            assert len(part.rgba) == 4 and part.rgba[3] == 1.0 and all(0 <= c <= 1 for c in part.rgba)


def test_sizes_follow_the_kind(procedural):
    by_kind = {}
    for occ in procedural:
        by_kind.setdefault(occ.kind, []).append(occ.size_m)
    assert all(0.15 <= s <= 0.2 for s in by_kind["spoon"])
    assert all(0.45 <= s <= 0.7 for s in by_kind["monitor"])
    assert all(1.2 <= s <= 1.9 for s in by_kind["sign"])


def test_every_procedural_object_compiles_and_renders(procedural):
    for occ in procedural:
        image = render(occ)
        assert image.shape == (120, 160, 3)
        covered = (image.max(axis=2) > 0).mean()   # the background is black
        assert covered > 0.01, f"{occ.object_id} covers only {covered:.1%} of the image"


# --- files ---------------------------------------------------------------------------

def test_write_load_round_trip(procedural, tmp_path):
    catalog_path = write_pool(procedural, tmp_path, SOURCES, seed=0)
    assert catalog_path == tmp_path / "catalog.json"
    loaded = load_pool(tmp_path)
    assert loaded == sorted(procedural, key=lambda o: o.object_id)
    catalog = json.loads(catalog_path.read_text())
    assert catalog["pool_version"] == 1 and catalog["seed"] == 0 and catalog["sources"] == SOURCES
    entry = catalog["objects"][0]
    assert set(entry) >= {"object_id", "kind", "source", "license", "source_path", "size_m",
                          "file", "sha256", "n_parts", "n_tri"}
    assert hashlib.sha256((tmp_path / entry["file"]).read_bytes()).hexdigest() == entry["sha256"]
    assert not list(tmp_path.glob(".*tmp*"))   # no temp files left behind


def test_same_objects_give_the_same_pool_hash(procedural, tmp_path):
    write_pool(procedural, tmp_path / "a", SOURCES)
    write_pool(list(reversed(procedural)), tmp_path / "b", SOURCES)
    assert pool_hash(tmp_path / "a") == pool_hash(tmp_path / "b")


def test_the_pool_hash_follows_the_objects_not_the_wheel_file(procedural, tmp_path):
    """Another build of the same wheel (other bytes, same meshes) keeps every version id; other meshes change it."""
    rebuilt = {name: dict(source, wheel_sha256="f" * 64) for name, source in SOURCES.items()}
    write_pool(procedural, tmp_path / "a", SOURCES)
    write_pool(procedural, tmp_path / "b", rebuilt)
    write_pool(procedural[:-1], tmp_path / "c", SOURCES)
    assert pool_hash(tmp_path / "a") == pool_hash(tmp_path / "b") != pool_hash(tmp_path / "c")


def test_load_pool_missing_dir_says_make_assets(tmp_path):
    with pytest.raises(OccluderPoolError, match="make assets") as error:
        load_pool(tmp_path / "nowhere")
    assert "nowhere" in str(error.value)
    with pytest.raises(OccluderPoolError, match="make assets"):
        pool_hash(tmp_path / "nowhere")


def test_load_pool_truncated_catalog_says_make_assets(procedural, tmp_path):
    path = write_pool(procedural[:3], tmp_path, SOURCES)
    path.write_bytes(path.read_bytes()[:40])
    with pytest.raises(OccluderPoolError, match="make assets") as error:
        load_pool(tmp_path)
    assert "catalog.json" in str(error.value)


def test_load_pool_detects_a_damaged_object_file(procedural, tmp_path):
    write_pool(procedural[:3], tmp_path, SOURCES)
    victim = sorted(tmp_path.glob("*.npz"))[0]
    victim.write_bytes(victim.read_bytes()[:-10])
    with pytest.raises(OccluderPoolError, match="make assets"):
        load_pool(tmp_path)


def test_build_pool_returns_at_once_when_complete(procedural, tmp_path, monkeypatch):
    write_pool(procedural, tmp_path, SOURCES, seed=0)
    before = pool_hash(tmp_path)

    def no_download(*args, **kwargs):
        raise AssertionError("build_pool must not download when the pool is complete")

    monkeypatch.setattr(wheel_objects, "fetch_wheel", no_download)
    assert build_pool(tmp_path, seed=0, progress=False) == tmp_path / "catalog.json"
    assert pool_hash(tmp_path) == before


# --- registry loaders on tiny fake wheels ---------------------------------------------

def _wheel(files: dict[str, str | bytes]) -> zipfile.ZipFile:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, data in files.items():
            archive.writestr(name, data)
    return zipfile.ZipFile(io.BytesIO(buffer.getvalue()))


def test_wheel_license_is_read_from_metadata():
    meta = "Metadata-Version: 2.1\nName: demo\nVersion: 1.0\nLicense: zlib\n"
    assert wheel_objects.wheel_license(_wheel({"demo-1.0.dist-info/METADATA": meta})) == "zlib"
    meta = "Metadata-Version: 2.1\nName: demo\nVersion: 1.0\nClassifier: License :: OSI Approved :: MIT License\n"
    assert wheel_objects.wheel_license(_wheel({"demo-1.0.dist-info/METADATA": meta})) == "MIT"
    files = {"demo-1.0.dist-info/METADATA": "Name: demo\n", "demo-1.0.dist-info/licenses/LICENSE": "MIT License\n\n..."}
    assert wheel_objects.wheel_license(_wheel(files)) == "MIT"


def test_mjcf_parts_are_placed_by_the_xml_and_skip_collision_geoms():
    # a two-part object: a box at the origin and a mesh cube lifted by its body and geom offsets
    corners = [(x, y, z) for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)]
    faces = [(1, 4, 2), (1, 3, 4), (5, 6, 8), (5, 8, 7), (1, 2, 6), (1, 6, 5),
             (2, 4, 8), (2, 8, 6), (4, 3, 7), (4, 7, 8), (3, 1, 5), (3, 5, 7)]
    cube = "".join(f"v {x} {y} {z}\n" for x, y, z in corners) + "".join(f"f {a} {b} {c}\n" for a, b, c in faces)
    top = """<mujoco><include file="assets/deps.xml"/><worldbody><body pos="0 0 1">
      <geom type="box" size=".5 .5 .1" rgba="1 0 0 1" contype="0" conaffinity="0"/>
      <body pos="0 0 .5"><geom type="mesh" mesh="cube" pos="0 0 .2" material="blue" contype="0" conaffinity="0"/></body>
      <geom type="sphere" size="3" rgba="0 1 0 .5"/></body></worldbody></mujoco>"""
    deps = """<mujocoinclude><asset><texture name="t" type="2d" file="../textures/x.png"/>
      <material name="blue" rgba="0 0 1 1" texture="t"/><mesh name="cube" file="meshes/cube.obj" scale=".1 .1 .1"/>
      </asset></mujocoinclude>"""
    wheel = _wheel({"pkg/objects/thing.xml": top, "pkg/objects/assets/deps.xml": deps,
                    "pkg/objects/meshes/cube.obj": cube})
    pieces = wheel_objects._mjcf_pieces(*wheel_objects._mjcf_from_wheel(wheel, "pkg/objects/thing.xml"), None)
    assert len(pieces) == 2   # the colliding sphere is not drawn
    (box_v, _, box_rgba), (cube_v, _, cube_rgba) = pieces
    assert box_rgba[:3] == pytest.approx((1, 0, 0)) and cube_rgba[:3] == pytest.approx((0, 0, 1))
    assert box_v.min(axis=0) == pytest.approx([-0.5, -0.5, 0.9], abs=1e-6)
    assert cube_v.min(axis=0) == pytest.approx([-0.1, -0.1, 1.6], abs=1e-6)
    assert cube_v.max(axis=0) == pytest.approx([0.1, 0.1, 1.8], abs=1e-6)
    occ = occluders.make_occluder("test-thing", "thing", "test", "MIT", "pkg/objects/thing.xml", 0.5, pieces)
    assert len(occ.parts) == 2 and occ.size_m == pytest.approx(0.5)
    compile_occluder(occ)


def test_urdf_visuals_use_origin_scale_and_our_colours():
    urdf = """<robot name="t"><link name="base">
      <visual><origin xyz="0 0 1" rpy="0 0 0"/><geometry><mesh filename="m.obj" scale="2 2 2"/></geometry></visual>
      <visual><origin xyz="1 0 0" rpy="0 0 1.5707963"/><geometry><box size="0.2 0.4 0.1"/></geometry>
        <material name="c"><color rgba="0 1 0 1"/></material></visual>
      <collision><geometry><box size="9 9 9"/></geometry></collision></link></robot>"""
    tetra = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    wheel = _wheel({"pybullet_data/t/t.urdf": urdf, "pybullet_data/t/m.obj": tetra})
    colours = [(1.0, 0.0, 0.0, 1.0), (0.0, 0.0, 1.0, 1.0)]
    (mesh_v, _, mesh_rgba), (box_v, _, box_rgba) = wheel_objects._urdf_pieces(wheel, "pybullet_data/t/t.urdf", colours)
    assert mesh_v.min(axis=0) == pytest.approx([0, 0, 1]) and mesh_v.max(axis=0) == pytest.approx([2, 2, 3])
    assert box_v.min(axis=0) == pytest.approx([0.8, -0.1, -0.05], abs=1e-6)   # the box is turned 90 degrees
    assert mesh_rgba == colours[0] and box_rgba == colours[1]


def test_main_help_explains_the_flags(capsys):
    with pytest.raises(SystemExit) as exit_info:
        make_assets.main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert "--out" in out and "--seed" in out


# --- the real pool (`make test` runs `make assets` first) -----------------------------------

def test_real_pool_has_enough_objects_from_every_source():
    pool = load_pool(REAL_POOL)  # OccluderPoolError naming `make assets` when it was not built
    counts = {}
    for occ in pool:
        counts[occ.source] = counts.get(occ.source, 0) + 1
        assert 0.05 <= occ.size_m <= 2.0, occ.object_id
        assert occ.n_tri <= occluders.MAX_TRIANGLES
    assert len(pool) >= 60
    assert sum(n for s, n in counts.items() if s != "procedural") >= 25
    assert {"pybullet==3.2.7", "robosuite==1.5.2", "metaworld==3.1.1", "procedural"} <= set(counts)
    licenses = {occ.source: occ.license for occ in pool}
    assert licenses["pybullet==3.2.7"] == "zlib" and licenses["robosuite==1.5.2"] == "MIT"
