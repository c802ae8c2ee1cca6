import pytest

from pipelines.quality import format_report, realism_report
from schemas.tables import SCENES, SCORES
from tests.schemas.test_tables import scene_row, score_row, undetected_row


def tables():
    rows = []
    # scene 0 (train): score falls as occlusion grows; scene 1 (val): one miss, one clear cell
    for gx, occ in enumerate([0.0, 0.02, 0.1, 0.3, 0.5]):
        rows.append(score_row(scene_id=0, gx=gx, occlusion=occ, score=0.95 - occ, correct=occ < 0.4))
    rows.append(undetected_row(scene_id=0, gx=5, occlusion=0.8))
    rows.append(score_row(scene_id=1, gx=0, occlusion=0.0, score=0.9, correct=False))
    rows.append(undetected_row(scene_id=1, gx=1, occlusion=0.6))
    scenes = SCENES.from_rows([scene_row(scene_id=0, split="train"), scene_row(scene_id=1, split="val")])
    return SCORES.from_rows(rows), scenes


def test_report_numbers():
    scores, scenes = tables()
    report = realism_report(scores, scenes)
    train, val, overall = report["train"], report["val"], report["overall"]
    assert train["cells"] == 6 and train["detection_rate"] == pytest.approx(5 / 6)
    assert train["spearman_score_occlusion"] == pytest.approx(-1.0)
    assert train["rank1_unoccluded"] == 1.0 and val["rank1_unoccluded"] == 0.0
    assert overall["rank1_unoccluded"] == pytest.approx(2 / 3)
    assert train["mean_score_unoccluded"] == pytest.approx((0.95 + 0.93) / 2)
    assert train["mean_score_occluded"] == pytest.approx((0.85 + 0.65 + 0.45) / 3)
    assert report["goals"]["rank1_unoccluded"]["met"] is False
    assert report["goals"]["spearman_score_occlusion"]["met"] is True
    text = format_report(report)
    assert "NOT MET" in text and "train" in text


def test_report_without_variation_gives_no_correlation():
    scores, scenes = tables()
    val_only = scores.filter(scores.column("scene_id").to_numpy() == 1)
    report = realism_report(val_only, scenes)
    assert report["overall"]["spearman_score_occlusion"] is None
    assert report["goals"]["spearman_score_occlusion"]["met"] is False


def test_detection_by_occlusion_bins_by_hand():
    report = realism_report(*tables())
    assert report["train"]["detection_by_occlusion"] == {"0.00-0.05": 1.0, "0.05-0.15": 1.0, "0.15-0.30": None,
                                                          "0.30-0.50": 1.0, "0.50-1.00": 0.5}
    assert report["overall"]["cells"] == 8 and report["overall"]["detected"] == 6
    assert report["overall"]["unoccluded_detected_cells"] == 3


def test_spearman_ranks_ties_by_their_average_as_scipy_does():
    rows = [score_row(scene_id=0, gx=gx, occlusion=occ, score=score, correct=True)
            for gx, (occ, score) in enumerate([(0.1, 0.9), (0.1, 0.8), (0.2, 0.8), (0.3, 0.5)])]
    report = realism_report(SCORES.from_rows(rows), SCENES.from_rows([scene_row(scene_id=0, split="train")]))
    # average ranks: occlusion (1.5, 1.5, 3, 4), score (4, 2.5, 2.5, 1) -> Pearson of the ranks, by hand
    occ, score = [1.5, 1.5, 3, 4], [4, 2.5, 2.5, 1]
    mo, ms = sum(occ) / 4, sum(score) / 4
    cov = sum((a - mo) * (b - ms) for a, b in zip(occ, score))
    norm = (sum((a - mo) ** 2 for a in occ) * sum((b - ms) ** 2 for b in score)) ** 0.5
    assert report["train"]["spearman_score_occlusion"] == pytest.approx(cov / norm, abs=1e-12)
