"""How large must the render window be? Extents of what each detected view uses, in face heights.

    python -m benchmarks.window                 # writes benchmarks/results/window.json
    python -m benchmarks.window --scenes 6 --grid 20

Renders full frames (`camera.window = "full"`) with a wide detection window (3.0) on
default scenes and measures, for every detected cell, how far from the projected face
centre the detector box, the saved crop, dlib's alignment chip and the face mask reach,
in projected face heights (the unit of `camera.window_scale` and `face.roi_scale`). It
also re-runs the detector in narrower windows on the same pixels and counts how often
the result changes. The smallest safe `camera.window_scale` is twice the largest reach;
the detector box alone bounds `face.roi_scale`.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import dlib  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks.results import RESULTS, write_result  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.dataset import local_worker  # noqa: E402
from pipelines.face.dlib_resnet import CHIP_PADDING, CHIP_SIZE  # noqa: E402
from pipelines.face.observe import crop_box  # noqa: E402
from pipelines.sim.grid import camera_position, cell_offsets  # noqa: E402
from pipelines.sim.render import Renderer  # noqa: E402
from pipelines.sweep import plan_scenes  # noqa: E402

WIDE = 3.0
CANDIDATES = (1.6, 1.8, 2.0, 2.2, 2.5)


def reach(points: np.ndarray, centre: tuple[float, float], face_px: float) -> float:
    """Largest |dx| or |dy| of the points from the centre, in face heights."""
    return float(np.abs(np.asarray(points, np.float64) - np.asarray(centre)).max() / face_px)


def iou(a, b) -> float:
    w = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    area = lambda r: (r[2] - r[0]) * (r[3] - r[1])  # noqa: E731
    return w * h / (area(a) + area(b) - w * h)


def corners(box) -> np.ndarray:
    x0, y0, x1, y1 = box
    return np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]], np.float64)


def chip_corners(detection) -> np.ndarray:
    """Corners of the (rotated) image region dlib's get_face_chip samples."""
    x0, y0, x1, y1 = detection.box
    points = [dlib.point(int(round(x)), int(round(y))) for x, y in detection.landmarks]
    details = dlib.get_face_chip_details(dlib.full_object_detection(dlib.rectangle(x0, y0, x1, y1), points), CHIP_SIZE, CHIP_PADDING)
    r, angle = details.rect, details.angle
    cx, cy = (r.left() + r.right()) / 2, (r.top() + r.bottom()) / 2
    half = np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]]) * [(r.right() - r.left()) / 2, (r.bottom() - r.top()) / 2]
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return half @ rot.T + [cx, cy]


def face_mask_box(renderer: Renderer) -> np.ndarray | None:
    """Full-frame pixel corners of the face mask's bounding box (face drawn alone, full frame)."""
    mask = renderer.face_mask("face")
    ys, xs = np.nonzero(mask) if mask is not None else ((), ())
    return None if len(xs) == 0 else corners((xs.min(), ys.min(), xs.max() + 1, ys.max() + 1))


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=6, help="default-config scenes to measure (default: %(default)s)")
    parser.add_argument("--grid", type=int, default=20, help="grid cells per side (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=RESULTS / "window.json", help="result JSON (default: %(default)s)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)

    config = load_config("configs/default.toml", ["camera.window=full", f"camera.window_scale={WIDE}", f"face.roi_scale={WIDE}", f"grid.cols={args.grid}", f"grid.rows={args.grid}"])
    worker = local_worker(config)
    observer, backend, face = worker.observer, worker.observer.backend, config.face
    focal = (config.camera.height / 2.0) / np.tan(np.radians(config.camera.fovy) / 2.0)
    reaches: dict[str, list[float]] = {"box": [], "box_size": [], "box_offset": [], "crop": [], "chip": [], "face_mask": []}
    changed = {scale: 0 for scale in CANDIDATES}
    cells = detected = 0
    offsets_h, offsets_v = cell_offsets(args.grid, args.grid, config.grid.spacing)
    for plan in plan_scenes(config)[: args.scenes]:
        staged = worker.stage(plan.seed, plan.split)
        scene, human = staged.scene, staged.human
        print(f"scene {plan.scene_id}: human {human.human_id}, face height {human.face_height:.3f} m")
        for off_v in offsets_v:
            for off_h in offsets_h:
                scene.set_camera(camera_position(human.face_center, config.grid.distance, off_h, off_v))
                view = observer.look(scene, human, embed=False, occlusion=False, depth=False)
                (_, (cx, cy)) = observer.roi(scene, human)
                face_px = human.face_height * focal / config.grid.distance
                cells += 1
                mask = face_mask_box(renderer=worker.renderer)
                if mask is not None:
                    reaches["face_mask"].append(reach(mask, (cx, cy), face_px))
                for scale in CANDIDATES:
                    half = 0.5 * scale * face_px
                    roi = (max(0, int(cx - half)), max(0, int(cy - half)), min(config.camera.width, int(cx + half)), min(config.camera.height, int(cy + half)))
                    narrow = backend.detect(view.frame.rgb, roi=roi, expected=(cx, cy))
                    changed[scale] += (narrow is None) != (view.detection is None) or (narrow is not None and iou(narrow.box, view.detection.box) < 0.5)
                if view.detection is None:
                    continue
                detected += 1
                reaches["box"].append(reach(corners(view.detection.box), (cx, cy), face_px))
                x0, y0, x1, y1 = view.detection.box
                reaches["box_size"].append(max(x1 - x0, y1 - y0) / face_px)
                reaches["box_offset"].append(reach([[(x0 + x1) / 2, (y0 + y1) / 2]], (cx, cy), face_px))
                reaches["crop"].append(reach(corners(crop_box(view.detection.box, face.crop_margin, face.crop_height, face.crop_width)), (cx, cy), face_px))
                reaches["chip"].append(reach(chip_corners(view.detection), (cx, cy), face_px))
    worker.close()
    summary = {name: {"max": round(max(v), 3), "p99.9": round(float(np.percentile(v, 99.9)), 3), "median": round(float(np.median(v)), 3)}
               for name, v in reaches.items() if v}
    needed = max(summary[k]["max"] for k in ("box", "crop", "chip", "face_mask"))
    result = {
        "benchmark": "window",
        "setup": {"config": "configs/default.toml", "scenes": args.scenes, "grid": args.grid, "cells": cells, "detected": detected,
                  "wide_roi_scale": WIDE},
        "reach_face_heights": summary,
        "smallest_safe_window_scale": round(2 * needed, 3),
        "detections_changed_by_narrower_window": {str(k): v for k, v in changed.items()},
        "detections_changed_fraction": {str(k): round(v / cells, 5) for k, v in changed.items()},
    }
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
