"""Image work, OpenCV against PIL in the same run: encode per cell, decode + augment per sample,
and the trainer's input pipeline before (PIL + torchvision, commit 196e605) and now.

    python -m benchmarks.images --data /tmp/policy-data/policy/latest    # writes benchmarks/results/images.json

1. Encode: real rendered views (smoke config, 3 scenes x 6x6 cells); each detected view is
   cropped, resized and encoded the way the sweep did before issue 14 (PIL: bilinear /
   nearest resize, PIL JPEG and PNG; `pil_encode_crops` below, kept as the reference) and
   the way it does now (`pipelines.face.observe.encode_crops`, OpenCV). Pixels are compared
   after decoding; the depth crops must be equal.
2. Decode + augment: the same recorded samples through the old trainer's `decode_crops`
   (run from a temporary git worktree of 196e605) and through today's `decode_crops`.
3. Input pipeline: whole augmented train batches per second, old `batches()` and new.
"""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from benchmarks.results import RESULTS, write_result
from pipelines.config import load_config
from pipelines.dataset import local_worker
from pipelines.face.observe import crop_box, encode_crops
from pipelines.sim.grid import FORWARD, camera_position, cell_offsets
from pipelines.sweep import plan_scenes
from schemas.info import open_version
from schemas.samples import decode_depth, decode_face, depth_millimetres, read_samples

REPO = Path(__file__).resolve().parent.parent
BEFORE = "196e605"  # the trainer's PIL + torchvision pipeline (before issue 12); the sweep's PIL encoder lived until issue 14


def pil_encode_crops(view, face) -> tuple[bytes, bytes]:
    """The sweep's crop encoder before issue 14 (PIL), the reference for the OpenCV one."""
    region = view.frame.local(tuple(int(round(v)) for v in crop_box(view.detection.box, face.crop_margin, face.crop_height, face.crop_width)))
    size = (face.crop_width, face.crop_height)
    rgb = Image.fromarray(view.frame.rgb).crop(region).resize(size, Image.BILINEAR)
    depth_m = Image.fromarray(view.frame.depth, mode="F").crop(region).resize(size, Image.NEAREST)
    jpg, png = io.BytesIO(), io.BytesIO()
    rgb.save(jpg, format="JPEG", quality=face.jpeg_quality)
    Image.fromarray(depth_millimetres(np.asarray(depth_m))).save(png, format="PNG")
    return jpg.getvalue(), png.getvalue()


def rendered_views(scenes: int, side: int) -> tuple[list, object]:
    config = load_config(REPO / "configs" / "smoke.toml", [f"splits.train_scenes={scenes}", "splits.val_scenes=0"])
    worker = local_worker(config)
    views = []
    offsets_h, offsets_v = cell_offsets(side, side, config.grid.spacing * 20 / side)
    for plan in plan_scenes(config):
        staged = worker.stage(plan.seed, plan.split)
        for off_v in offsets_v:
            for off_h in offsets_h:
                staged.scene.set_camera(camera_position(staged.human.face_center, config.grid.distance, off_h, off_v), FORWARD)
                view = worker.observer.look(staged.scene, staged.human, embed=False)
                if view.detection is not None:
                    views.append(view)
    worker.close()
    return views, config.face


def per_call_ms(fn, items, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for item in items:
            fn(item)
        best = min(best, (time.perf_counter() - start) / len(items) * 1000)
    return round(best, 4)


def encode_comparison(views, face) -> dict:
    old = [pil_encode_crops(v, face) for v in views]
    new = [encode_crops(v, face) for v in views]
    rgb_diff = np.stack([np.abs(decode_face(a).astype(int) - decode_face(b)) for (a, _), (b, _) in zip(old, new)])
    depth_equal = all(np.array_equal(decode_depth(a), decode_depth(b)) for (_, a), (_, b) in zip(old, new))
    levels = {}
    depths = [decode_depth(p) for _, p in new]
    for level in (1, 3, 6):
        start = time.perf_counter()
        size = sum(len(cv2.imencode(".png", d, [cv2.IMWRITE_PNG_COMPRESSION, level])[1]) for d in depths)
        levels[str(level)] = {"bytes_per_crop": round(size / len(depths)), "ms": round((time.perf_counter() - start) / len(depths) * 1000, 3)}
    pil_ms, cv_ms = per_call_ms(lambda v: pil_encode_crops(v, face), views), per_call_ms(lambda v: encode_crops(v, face), views)
    return {"views": len(views), "pil_ms_per_cell": pil_ms, "opencv_ms_per_cell": cv_ms, "speedup": round(pil_ms / cv_ms, 2),
            "face_abs_diff_mean": round(float(rgb_diff.mean()), 4), "face_abs_diff_max": int(rgb_diff.max()),
            "face_abs_diff_p99": float(np.percentile(rgb_diff, 99)), "depth_equal": depth_equal,
            "jpeg_bytes_pil": round(float(np.mean([len(a) for a, _ in old]))), "jpeg_bytes_opencv": round(float(np.mean([len(a) for a, _ in new]))),
            "png_bytes_pil": round(float(np.mean([len(b) for _, b in old]))), "png_bytes_opencv": round(float(np.mean([len(b) for _, b in new]))),
            "png_levels_opencv": levels}


OLD_CODE = """
import json, sys, time
import numpy as np
from schemas.info import open_version
from training.fit.data import DataSpec, batches, decode_crops, label_index
from training.fit.data import _raw_samples
version = open_version(sys.argv[1]); count = int(sys.argv[2])
samples = [s for _, s in zip(range(count), _raw_samples([str(p) for p in version.shard_files("val")]))]
def run():
    for i, s in enumerate(samples):
        decode_crops(s["face.jpg"], s["depth.png"], i)
run(); start = time.perf_counter(); run(); decode_ms = (time.perf_counter() - start) / len(samples) * 1000
plain = [decode_crops(s["face.jpg"], s["depth.png"], None)[0].numpy().tolist() for s in samples[:20]]
spec = DataSpec(version, label_index(version, "ec"), "train", 64, 0, augment=True, shuffle=True)
stream = batches(spec, 0); next(stream); n, start = 0, time.perf_counter()
for batch in stream:
    n += len(batch["key"])
    if n >= count: break
print(json.dumps({"decode_augment_ms": decode_ms, "pipeline_samples_per_s": n / (time.perf_counter() - start), "plain": plain}))
"""


def before_pipeline(data: Path, count: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "before"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), BEFORE], check=True, capture_output=True)
        try:
            done = subprocess.run([sys.executable, "-c", OLD_CODE, str(data), str(count)], cwd=tree, capture_output=True, text=True,
                                  env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}, check=True)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], check=True, capture_output=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def after_pipeline(data: Path, count: int) -> dict:
    import torch

    from benchmarks.train import pipeline_rate
    from training.crops.reader import augment, decode_crops, load_crops
    from training.fit.data import DataSpec, label_index

    torch.set_num_threads(1)
    version = open_version(data)
    samples = [s for shard in version.shard_files("val") for s in read_samples(shard)][:count]

    def run():
        for i, s in enumerate(samples):
            image, depth = load_crops(s["face.jpg"], s["depth.png"])
            augment(image, depth, i)

    run()
    start = time.perf_counter()
    run()
    decode_ms = (time.perf_counter() - start) / len(samples) * 1000
    plain = [decode_crops(s["face.jpg"], s["depth.png"])[0].numpy() for s in samples[:20]]
    spec = DataSpec(version, label_index(version, "ec"), "train", 64, 0, augment=True, shuffle=True)
    rates = {workers: pipeline_rate(spec, workers, count) for workers in (0, 2)}
    return {"decode_augment_ms": decode_ms, "pipeline_samples_per_s": rates, "plain": plain}


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=Path("/tmp/policy-data/policy/latest"), help="a version with 'ec' labels")
    parser.add_argument("--scenes", type=int, default=3)
    parser.add_argument("--side", type=int, default=6)
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--out", type=Path, default=RESULTS / "images.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)
    views, face = rendered_views(args.scenes, args.side)
    encode = encode_comparison(views, face)
    print(f"encode per cell: PIL {encode['pil_ms_per_cell']} ms, OpenCV {encode['opencv_ms_per_cell']} ms ({encode['speedup']}x); "
          f"face |diff| mean {encode['face_abs_diff_mean']} max {encode['face_abs_diff_max']}; depth equal {encode['depth_equal']}")
    old, new = before_pipeline(args.data, args.samples), after_pipeline(args.data, args.samples)
    plain_old = np.array(old.pop("plain"), dtype=np.float32)
    plain_new = np.stack(new.pop("plain"))
    result = {"encode": encode,
              "decode_augment": {"samples": args.samples, "pil_torchvision_ms": round(old["decode_augment_ms"], 4),
                                 "opencv_ms": round(new["decode_augment_ms"], 4),
                                 "speedup": round(old["decode_augment_ms"] / new["decode_augment_ms"], 2),
                                 "unaugmented_input_abs_diff_max": float(np.abs(plain_old - plain_new).max())},
              "pipeline_samples_per_s": {"before_pil_torchvision_0_workers": round(old["pipeline_samples_per_s"], 1),
                                         "now_0_workers": round(new["pipeline_samples_per_s"][0], 1),
                                         "now_2_workers": round(new["pipeline_samples_per_s"][2], 1)},
              "before_commit": BEFORE, "data": str(args.data)}
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
