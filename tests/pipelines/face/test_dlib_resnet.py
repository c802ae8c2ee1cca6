"""dlib's face ResNet run in PyTorch: same descriptors as dlib itself, clear errors for a wrong model file."""

import dlib
import numpy as np
import pytest

from core.errors import UserError
from pipelines.config import load_config
from pipelines.face.backends import DlibBackend, model_dir
from pipelines.face.dlib_resnet import ModelFileError, load_dlib_resnet, read_records
from pipelines.face.gallery import view_directions
from pipelines.face.observe import Observer
from pipelines.resolved import resolve_humans
from pipelines.sim.render import Renderer
from pipelines.sim.scene import build_scene

MODEL = "dlib_face_recognition_resnet_model_v1.dat"


@pytest.fixture(scope="module")
def faces():
    """Aligned chips of real rendered faces (3 humans x 5 gallery views) with dlib's own descriptors."""
    config = load_config("configs/smoke.toml")
    pack = resolve_humans(config)
    renderer = Renderer(config.camera.width, config.camera.height)
    dlib_backend = DlibBackend(runtime="dlib")
    observer = Observer(renderer, dlib_backend, config.camera, config.face)
    chips, reference = [], []
    for human_id in pack.ids[:3]:
        human = pack.load(human_id)
        scene = build_scene(human, [], config.camera)
        renderer.bind(scene)
        for direction in view_directions(config.gallery).values():
            scene.set_camera(human.face_center + config.gallery.distance * direction, forward=-direction)
            view = observer.look(scene, human, embed=False, occlusion=False)
            assert view.detection is not None
            chips.append(observer.chip(view))
            # dlib's own path: chip extraction and network inside compute_face_descriptor
            d = view.detection.shifted(-view.frame.origin[0], -view.frame.origin[1])  # into the rendered window
            points = [dlib.point(int(round(x)), int(round(y))) for x, y in d.landmarks]
            shape = dlib.full_object_detection(dlib.rectangle(*d.box), points)
            reference.append(np.asarray(dlib_backend.encoder.compute_face_descriptor(view.frame.rgb, shape), np.float32))
    renderer.close()
    return np.stack(chips), np.stack(reference)


def test_torch_descriptors_equal_dlibs_on_rendered_faces(faces):
    chips, reference = faces
    torch_vectors = DlibBackend(runtime="torch").embed_chips(chips)
    assert torch_vectors.shape == (len(chips), 128) and torch_vectors.dtype == np.float32
    # float rounding only: far below the 0.04-0.25 same-person distances the scores depend on
    assert np.abs(torch_vectors - reference).max() < 1e-4
    # and the ranking of every pair of faces is unchanged
    ref_d = np.linalg.norm(reference[:, None] - reference[None], axis=2)
    new_d = np.linalg.norm(torch_vectors[:, None] - torch_vectors[None], axis=2)
    assert np.abs(ref_d - new_d).max() < 1e-4


def test_batching_does_not_change_a_descriptor(faces):
    chips, _ = faces
    backend = DlibBackend(runtime="torch")
    backend.batch_size = 4
    batched = backend.embed_chips(chips)
    single = np.stack([backend.embed_chips(c[None])[0] for c in chips])
    assert np.abs(batched - single).max() < 1e-5


def test_the_model_file_has_the_thesis_network_layout():
    records = read_records(model_dir() / MODEL)
    convs = [r for r in records if r.kind == "con"]
    assert len(convs) == 29 and convs[0].values["kernel"] == (7, 7) and convs[0].values["stride"] == (2, 2)
    assert [r.values["filters"] for r in convs[1::2]][-1] == 256
    assert records[1].values["mean"] == pytest.approx([122.782, 117.001, 104.298], abs=1e-3)


def test_a_truncated_model_file_is_refused_with_its_name(tmp_path):
    data = (model_dir() / MODEL).read_bytes()
    broken = tmp_path / "truncated.dat"
    broken.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match="truncated.dat"):
        load_dlib_resnet(broken)


def test_another_dlib_model_is_refused_with_its_name():
    other = model_dir() / "shape_predictor_5_face_landmarks.dat"
    with pytest.raises(ModelFileError, match="shape_predictor_5_face_landmarks.dat.*not dlib's face-recognition ResNet"):
        load_dlib_resnet(other)


def test_a_missing_model_file_names_the_fix(tmp_path):
    with pytest.raises(ModelFileError, match="missing.dat.*make setup"):
        load_dlib_resnet(tmp_path / "missing.dat")


def test_an_unknown_runtime_is_refused():
    with pytest.raises(UserError, match="runtime 'onnx'.*torch"):
        DlibBackend(runtime="onnx")
