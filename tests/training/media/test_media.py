"""Episode media without the simulator: videos decode, tiles and strips have their sizes, frames are drawn
once per cell, label arrows skip cells without a label, and media cost nothing when not asked for."""

from __future__ import annotations

import json
from types import SimpleNamespace

import av
import cv2
import numpy as np
import pytest

from core.errors import ArgumentError
from core.video import write_mp4
from training.live.episodes import EpisodePlan, EpisodeWorker, LiveView
from training.live.policies import Stay
from training.media.frames import TILE, StepNote, annotate_frame, crop_tile, filmstrip, move_words
from training.media.landscape import label_arrows, walks_figure
from training.media.replay import chosen_starts


def decoded(path) -> list[np.ndarray]:
    with av.open(str(path)) as container:
        return [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]


def test_write_mp4_is_h264_that_decodes_to_every_frame_padded_to_even_sizes(tmp_path):
    frames = [np.full((47, 63, 3), 40 * i, np.uint8) for i in range(5)]
    path = write_mp4(frames, tmp_path / "v.mp4", fps=2)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264" and stream.codec_context.pix_fmt == "yuv420p"
    out = decoded(path)
    assert len(out) == 5 and out[0].shape == (48, 64, 3)
    assert abs(float(out[4][:47, :63].mean()) - 160) < 4 and out[0][:47, :63].mean() < 4  # the frames in order
    assert not list(tmp_path.glob(".*tmp*"))


@pytest.mark.parametrize("frames", [[], [np.zeros((8, 8, 3), np.uint8), np.zeros((8, 10, 3), np.uint8)], [np.zeros((8, 8), np.uint8)]])
def test_write_mp4_refuses_no_frames_or_frames_of_mixed_shapes(frames, tmp_path):
    with pytest.raises(ArgumentError):
        write_mp4(frames, tmp_path / "v.mp4")
    assert not (tmp_path / "v.mp4").exists()


def test_move_words_and_the_annotated_frame_keeps_the_picture_between_its_banners():
    assert [move_words(m) for m in ((0, 0), (1, 0), (-1, 1), None)] == ["stay", "right", "left+up", "end"]
    rgb = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    drawn = annotate_frame(rgb, StepNote("model", 3, (1, 1), 0.91, False))
    band = 480 // 14
    assert np.array_equal(drawn[band:-band], rgb[band:-band])
    assert not np.array_equal(drawn[:band], rgb[:band]) and not np.array_equal(drawn[-band:], rgb[-band:])
    def red(frame):
        return ((frame[:band, :, 0] > 200) & (frame[:band, :, 1] < 90) & (frame[:band, :, 2] < 90)).sum()

    seen = annotate_frame(rgb, StepNote("model", 3, (1, 1), 0.91, True))
    assert red(drawn) > 50 and red(seen) < red(drawn) / 10  # FACE LOST is written in red, "detected" in green


def test_a_lost_face_is_a_grey_tile_and_the_strip_holds_every_step():
    face = cv2.imencode(".jpg", np.full((160, 128, 3), 200, np.uint8))[1].tobytes()
    seen, lost = crop_tile(face, StepNote("p", 0, (1, 0), 0.8, True)), crop_tile(None, StepNote("p", 1, None, 0.0, False))
    assert seen.shape == lost.shape == (TILE + 30, TILE, 3)
    assert seen[TILE // 2, TILE // 2].mean() > 190 and abs(float(lost[10, TILE // 2 + 30].mean()) - 110) < 2
    assert filmstrip([seen, lost, seen]).shape == (TILE + 30, 3 * TILE + 2 * 4, 3)


def test_label_arrows_skip_cells_without_a_label():
    dh = np.array([[1, 0, -128], [-1, 0, 0]], np.int8)
    dv = np.array([[0, 0, -128], [1, -1, 0]], np.int8)
    (xs, ys, us, vs), (sx, sy) = label_arrows(dh, dv)
    assert sorted(zip(xs.tolist(), ys.tolist(), us.tolist(), vs.tolist())) == [(0, 0, 1, 0), (0, 1, -1, 1), (1, 1, 0, -1)]
    assert sorted(zip(sx.tolist(), sy.tolist())) == [(1, 0), (2, 1)]


def test_walks_figure_writes_a_png(tmp_path):
    score = np.linspace(0.5, 0.9, 16).reshape(4, 4)
    detected = score > 0.55
    walks = {"stay": (np.array([1, 1]), np.array([1, 1])), "grid-optimal": (np.array([1, 2]), np.array([1, 2]))}
    path = walks_figure(score, detected, walks, tmp_path / "w.png", labels=(np.ones((4, 4), np.int8), np.zeros((4, 4), np.int8)), column="plan")
    assert cv2.imread(str(path)).shape[0] > 100


def test_chosen_starts_are_nearest_the_centre_among_those_that_show_a_face():
    grids = SimpleNamespace(shape=(2, 5, 5), detected=np.zeros((2, 5, 5), bool))
    grids.detected[0, 0, 0] = grids.detected[0, 1, 2] = grids.detected[0, 4, 4] = True
    cells = np.array([[s, y, x] for s in range(2) for y in range(5) for x in range(5)])
    assert chosen_starts(grids, cells, 5) == [1 * 5 + 2, 25 + 2 * 5 + 2]  # scene 0: (1, 2); scene 1: no face, the centre


def fake_worker(tmp_path, media_episodes: int):
    """An EpisodeWorker over a 3-cell world; counts the camera frames it renders."""
    w = EpisodeWorker.__new__(EpisodeWorker)
    w.setup = SimpleNamespace(start="any", max_redraws=0, policies=("stay", "right"), steps=2, media_episodes=media_episodes,
                              media_dir=str(tmp_path / "media"), rerun_episodes=0)

    class Right:
        def decide(self, ctx):
            return 1, 0

    w.policies = {"stay": Stay(), "right": Right()}
    w.stager = SimpleNamespace(scenario=SimpleNamespace(name="indoor"))
    rendered = []

    def view(ih, iv):
        return LiveView(ih * 0.02, iv * 0.02, (0.0, 0.0, 0.0), 0.0, ih < 2, 0.5 + 0.1 * ih, 0.5 + 0.1 * ih, True, None)

    w.views = lambda seed: (SimpleNamespace(human=SimpleNamespace(human_id=3)), view)

    def camera_frame(staged, live):
        rendered.append(live.offset_h)
        return np.full((48, 64, 3), 100, np.uint8)

    w.camera_frame = camera_frame
    return w, rendered


def test_a_media_episode_writes_every_policy_s_video_and_strip_rendering_each_cell_once(tmp_path):
    w, rendered = fake_worker(tmp_path, media_episodes=1)
    rows = w.run(EpisodePlan(0, 7))
    folder = tmp_path / "media" / "episode-0000"
    assert sorted(p.name for p in folder.iterdir()) == ["right-filmstrip.png", "right.mp4", "side-by-side.png", "stay-filmstrip.png", "stay.mp4",
                                                        "steps", "steps.json"]
    assert sorted(p.name for p in (folder / "steps").glob("frame-*.jpg")) == ["frame-0_0.jpg", "frame-1_0.jpg", "frame-2_0.jpg"]  # a still a cell
    steps = json.loads((folder / "steps.json").read_text())
    right = next(p for p in steps["policies"] if p["name"] == "right")
    assert steps["steps"] == 3 and right["pos"] == [[0, 0], [1, 0], [2, 0]] and right["moves"] == ["right", "right", ""]
    assert right["frames"][2] == "episode-0000/steps/frame-2_0.jpg" and all((folder.parent / f).is_file() for f in right["frames"])
    assert len(decoded(folder / "stay.mp4")) == 3 and len(decoded(folder / "right.mp4")) == 3
    assert sorted(rendered) == [0.0, 0.02, 0.04]  # stay's cell is right's start: drawn once
    assert cv2.imread(str(folder / "right-filmstrip.png")).shape[1] == 3 * TILE + 2 * 4
    w.run(EpisodePlan(1, 8))  # past media_episodes: nothing more
    assert not (tmp_path / "media" / "episode-0001").exists() and len(rows) == 6


def test_without_media_nothing_is_rendered_or_written(tmp_path):
    w, rendered = fake_worker(tmp_path, media_episodes=0)
    w.run(EpisodePlan(0, 7))
    assert rendered == [] and not (tmp_path / "media").exists()
