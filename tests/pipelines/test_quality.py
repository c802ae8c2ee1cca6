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
