"""`make labels` on the real smoke dataset: columns, lineage, replace-in-place, errors."""

import shutil

import pyarrow.parquet as pq
import pytest

from labelers.cli import main
from labelers.reference import reference_labels
from labelers.spec import builtin_specs, load_spec, make_spec
from labelers.store import check_labels, read_labels
from schemas.info import LABELS_FILE, open_version
from schemas.tables import SCORES, read_table
from tests.conftest import relist

pytestmark = pytest.mark.slow


@pytest.fixture
def version_dir(smoke_copy):
    return smoke_copy


def test_all_methods_label_detected_cells_inside_the_border(version_dir):
    assert main(["--data", str(version_dir), "--method", "all"]) == 0
    version = open_version(version_dir)
    table, lineage = read_labels(version)
    assert table.column_names == ["scene_id", "gx", "gy", "key", "ds", "ir", "ss", "ec", "plan"]
    scores = [r for p in version.scores_files() for r in read_table(p, SCORES).to_pylist()]
    inside = {r["key"] for r in scores if r["detected"] and 3 <= r["gx"] <= 4 and 3 <= r["gy"] <= 4}
    rows = table.to_pylist()
    assert {r["key"] for r in rows if r["ec"] is not None} == inside  # the 8x8 grid keeps a 2x2 interior
    assert {r["key"] for r in rows if r["plan"] is not None} == {r["key"] for r in scores if r["detected"]}  # plan: border 0
    assert set(lineage) == {"ds", "ir", "ss", "ec", "plan"}
    assert version.info.labels["ec"].hash == builtin_specs()["ec"].hash
    assert any(f.path == LABELS_FILE for f in version.info.files)


def test_border_one_variant_and_replacing_one_column_keeps_the_others(version_dir, tmp_path):
    variant = tmp_path / "ds_b1.toml"
    variant.write_text('name = "ds_b1"\nrule = "derivative"\nthreshold = 0.02\nborder = 1\n')
    ec_zero = tmp_path / "ec_zero.toml"
    ec_zero.write_text('name = "ec_zero"\nrule = "estimation_correction"\nwindow = 5\nsigma = 1.6666666666666667\nborder = 1\nmissing = "zero"\n')
    assert main(["--data", str(version_dir), "--spec", str(variant), "--spec", str(ec_zero), "--no-figures"]) == 0
    table, _ = read_labels(open_version(version_dir))
    assert table.num_rows > 0 and set(table.column_names) >= {"ds_b1", "ec_zero"}
    keys = table.column("key").to_pylist()
    before = pq.read_table(version_dir / LABELS_FILE).column("ec_zero")
    assert main(["--data", str(version_dir), "--spec", str(variant), "--no-figures"]) == 0
    after_table, _ = read_labels(open_version(version_dir))
    assert after_table.column_names == table.column_names  # a replaced column keeps its place
    assert after_table.column("key").to_pylist() == keys
    assert after_table.column("ec_zero").equals(before)  # untouched column kept as it was
    rows = after_table.to_pylist()
    assert all(1 <= r["gx"] <= 6 and 1 <= r["gy"] <= 6 for r in rows)


def test_labels_of_real_scores_match_the_oracle_and_cover_detected_cells(version_dir, tmp_path):
    variant = tmp_path / "ss_b1.toml"
    variant.write_text('name = "ss_b1"\nrule = "symmetric"\nwindow = 5\nsigma = 1.6666666666666667\nborder = 1\n')
    assert main(["--data", str(version_dir), "--spec", str(variant), "--no-figures"]) == 0
    version = open_version(version_dir)
    table, _ = read_labels(version)
    scores = [r for p in version.scores_files() for r in read_table(p, SCORES).to_pylist()]
    detected_inside = {r["key"] for r in scores if r["detected"] and 1 <= r["gx"] <= 6 and 1 <= r["gy"] <= 6}
    assert set(table.column("key").to_pylist()) == detected_inside
    spec = load_spec(variant)
    for row in table.to_pylist():
        grid = [[None] * 8 for _ in range(8)]
        for r in scores:
            if r["scene_id"] == row["scene_id"]:
                grid[r["gy"]][r["gx"]] = r["score"]
        h, v = reference_labels(grid, spec, row["gy"], row["gx"])
        assert row["ss_b1"]["h"] == pytest.approx(h, abs=1e-6) and row["ss_b1"]["v"] == pytest.approx(v, abs=1e-6)


def test_check_reports_stale_columns(version_dir, tmp_path):
    assert main(["--data", str(version_dir), "--check"]) == 1  # no labels yet
    assert main(["--data", str(version_dir), "--method", "ds", "--no-figures"]) == 0
    assert main(["--data", str(version_dir), "--check"]) == 0
    newer = make_spec(builtin_specs()["ds"].to_dict() | {"threshold": 0.03}, "newer")
    problems = check_labels(open_version(version_dir), {"ds": newer})
    assert len(problems) == 1 and "stale" in problems[0] and "'ds'" in problems[0]


@pytest.mark.parametrize("argv,needle", [
    (["--method", "xx"], "unknown method 'xx'"),
    (["--spec", "/nonexistent.toml"], "not found"),
])
def test_bad_requests_fail_and_leave_labels_untouched(version_dir, capsys, argv, needle):
    assert main(["--data", str(version_dir), "--method", "ds", "--no-figures"]) == 0
    before = (version_dir / LABELS_FILE).read_bytes()
    assert main(["--data", str(version_dir), *argv]) == 2
    assert needle in capsys.readouterr().err
    assert (version_dir / LABELS_FILE).read_bytes() == before


def test_scores_failing_the_schema_are_refused(version_dir, capsys):
    assert main(["--data", str(version_dir), "--method", "ds", "--no-figures"]) == 0
    before = (version_dir / LABELS_FILE).read_bytes()
    path = open_version(version_dir).scores_files("train")[0]
    pq.write_table(pq.read_table(path).drop_columns(["score"]), path)
    relist(version_dir, f"scores/{path.name}")
    assert main(["--data", str(version_dir), "--method", "all"]) == 2
    assert "columns differ" in capsys.readouterr().err
    assert (version_dir / LABELS_FILE).read_bytes() == before


def test_version_without_scores_says_how_to_make_them(version_dir, capsys):
    shutil.rmtree(version_dir / "scores")
    assert main(["--data", str(version_dir)]) == 2
    assert "make dataset" in capsys.readouterr().err
