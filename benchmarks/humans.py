"""Human sources side by side: generation and gallery cost, detection, identity separation.

    python -m benchmarks.humans                              # 40 generated identities (+ the thesis pack if present)
    python -m benchmarks.humans --count 1000 --cache /tmp/h --no-pack --out benchmarks/results/humans_1000.json

For each source: seconds per identity to generate (anny) and to build its 5-view gallery;
HOG detection of the unoccluded gallery views; same-identity distances (the 10 pairs of one
identity's 5 views) against different-identity distances (each pair of identities, same
view); the equal-error distance; rank-1 of each identity's front view against the other
four views of every identity. Writes benchmarks/results/humans.json.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from benchmarks.results import RESULTS, write_result  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.face.backends import backend_for  # noqa: E402
from pipelines.face.gallery import VIEWS, gallery_views, render_gallery  # noqa: E402
from pipelines.face.observe import Observer  # noqa: E402
from pipelines.resolved import (
    gallery_settings,
    humans_dir,
    resolve_humans,  # noqa: E402
)
from pipelines.sim.render import Renderer  # noqa: E402


def separation(gallery) -> dict:
    """Distances, equal-error distance and rank-1 from a gallery's embeddings (5 views per identity)."""
    ids = np.array(sorted(set(int(h) for h in gallery.human_ids)))
    views = np.stack([gallery.embeddings[gallery.human_ids == h] for h in ids])  # (N, 5, D)
    n = len(ids)
    pairs = [(a, b) for a in range(len(VIEWS)) for b in range(a + 1, len(VIEWS))]
    same = np.concatenate([np.linalg.norm(views[:, a] - views[:, b], axis=1) for a, b in pairs])
    different = []
    for v in range(len(VIEWS)):
        d = np.linalg.norm(views[:, None, v] - views[None, :, v], axis=-1)
        different.append(d[np.triu_indices(n, 1)])
    different = np.concatenate(different)
    thresholds = np.linspace(0, 1.5, 1501)
    false_reject = np.array([(same > t).mean() for t in thresholds])
    false_accept = np.array([(different <= t).mean() for t in thresholds])
    k = int(np.argmin(np.abs(false_reject - false_accept)))
    # rank-1: each front view against the other four views of every identity
    probes = views[:, 0]
    references = views[:, 1:].reshape(-1, views.shape[-1])
    owner = np.repeat(np.arange(n), len(VIEWS) - 1)
    nearest = np.empty(n, np.int64)
    for start in range(0, n, 256):
        d = np.linalg.norm(probes[start:start + 256, None] - references[None], axis=-1)
        nearest[start:start + 256] = owner[np.argmin(d, axis=1)]
    bins = np.linspace(0, 1.2, 25)
    return {
        "identities": n,
        "same_distance": {"min": float(same.min()), "mean": float(same.mean()), "max": float(same.max())},
        "different_distance": {"min": float(different.min()), "mean": float(different.mean()), "max": float(different.max())},
        "equal_error_distance": float(thresholds[k]), "equal_error_rate": float((false_reject[k] + false_accept[k]) / 2),
        "rank1_front_vs_other_views": float((nearest == np.arange(n)).mean()),
        "histogram_bins": bins.round(3).tolist(),
        "same_histogram": np.histogram(same, bins)[0].tolist(),
        "different_histogram": np.histogram(different, bins)[0].tolist(),
    }


def views_detected(pack, config, settings, human_ids) -> dict[int, int]:
    """How many of its gallery views the detector finds, for each of `human_ids`."""
    renderer = Renderer(settings.camera.width, settings.camera.height)
    observer = Observer(renderer, backend_for(config.face), settings.camera, config.face)
    try:
        return {human_id: sum(view.detection is not None for _, view in gallery_views(pack, human_id, observer, settings, embed=False))
                for human_id in human_ids}
    finally:
        renderer.close()


def measure(config, label: str) -> dict:
    start = time.perf_counter()
    pack = resolve_humans(config)
    generated_s = time.perf_counter() - start
    settings = gallery_settings(config)
    start = time.perf_counter()
    gallery = render_gallery(pack, settings)
    gallery_s = time.perf_counter() - start
    total = len(pack.ids)
    detected_views = (total - len(gallery.skipped)) * len(VIEWS) + sum(views_detected(pack, config, settings, gallery.skipped).values())
    result = {
        "source": label, "count": total, "generate_s": round(generated_s, 1), "gallery_s": round(gallery_s, 1),
        "generate_s_per_identity": round(generated_s / total, 3), "gallery_s_per_identity": round(gallery_s / total, 3),
        "identities_with_all_views_detected": total - len(gallery.skipped),
        "views_detected": detected_views, "views": total * len(VIEWS), "view_detection_rate": detected_views / (total * len(VIEWS)),
        "skipped": list(gallery.skipped),
        **separation(gallery),
    }
    print(f"{label}: {result['identities']} identities, rank-1 {result['rank1_front_vs_other_views']:.3f}, "
          f"EER distance {result['equal_error_distance']:.3f}, {result['generate_s_per_identity']} s + "
          f"{result['gallery_s_per_identity']} s per identity", flush=True)
    return result


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="configs/default.toml")
    parser.add_argument("--count", type=int, default=None, help="generated identities (default: the config's humans.count)")
    parser.add_argument("--cache", default=None, help="cache folder for humans and galleries (default: the config's)")
    parser.add_argument("--no-pack", action="store_true", help="skip the thesis pack even where it exists")
    parser.add_argument("--out", type=Path, default=RESULTS / "humans.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    overrides = [("assets.cache", args.cache)] if args.cache else []
    overrides += [("humans.count", args.count)] if args.count else []
    results = {"generated": measure(load_config(args.config, overrides), "anny")}
    pack_config = load_config(args.config, overrides + [("assets.humans", "pack")])
    if not args.no_pack and humans_dir(pack_config).is_dir():
        results["thesis_pack"] = measure(pack_config, "thesis pack")
    write_result({"config": args.config, "cores": os.cpu_count(), **results}, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
