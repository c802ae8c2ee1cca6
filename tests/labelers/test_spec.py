import pytest

from labelers.spec import SpecError, builtin_specs, load_spec, make_spec


def test_builtin_specs_carry_the_thesis_parameters():
    specs = builtin_specs()
    assert list(specs) == ["ds", "ir", "ss", "ec", "plan"]
    assert (specs["ds"].rule, specs["ds"].threshold, specs["ds"].smoothing, specs["ds"].border) == ("derivative", 0.02, 3, 3)
    assert (specs["ir"].window, specs["ir"].threshold) == (3, 0.15)
    for name in ("ss", "ec"):
        assert specs[name].window == 5 and specs[name].sigma == pytest.approx(5 / 3) and specs[name].none_threshold == 0.0
        assert specs[name].soft
    assert all(specs[name].missing == "skip" for name in ("ds", "ir", "ss", "ec"))
    plan = specs["plan"]
    assert (plan.rule, plan.horizon, plan.margin, plan.smoothing, plan.border, plan.missing) == ("plan", 10, 0.01, 3, 0, "zero")


@pytest.mark.parametrize(
    "changes,needle",
    [
        ({"colour": 1}, "unknown key 'colour'"),
        ({"smoothing": 4}, "smoothing = 4 is invalid; must be an odd integer"),
        ({"threshold": -0.1}, "threshold = -0.1 is invalid"),
        ({"rule": "magic"}, "rule 'magic' is unknown"),
        ({"missing": "drop"}, "choose one of ['skip', 'zero']"),
        ({"window": 3}, "key 'window' is not used by rule 'derivative'"),
        ({"name": "Bad Name"}, "name 'Bad Name'"),
        ({"name": "key"}, "not a key column"),
        ({"border": True}, "border = True is invalid"),
    ],
)
def test_invalid_specs_name_the_key(changes, needle):
    data = {"name": "ds", "rule": "derivative", "threshold": 0.02} | changes
    with pytest.raises(SpecError) as info:
        make_spec(data, "variant.toml")
    assert needle in str(info.value) and "variant.toml" in str(info.value)


def test_rule_parameters_are_required():
    with pytest.raises(SpecError, match="needs key 'window'"):
        make_spec({"name": "x", "rule": "symmetric", "sigma": 1.0}, "x.toml")


def test_a_variant_is_a_file_and_its_hash_tracks_parameters(tmp_path):
    path = tmp_path / "ec_zero.toml"
    path.write_text('name = "ec_zero"\nrule = "estimation_correction"\nwindow = 5\nsigma = 1.6666666666666667\nmissing = "zero"\n')
    variant = load_spec(path)
    assert variant.name == "ec_zero" and variant.missing == "zero" and variant.none_threshold == 0.0
    assert variant.hash != builtin_specs()["ec"].hash
    assert make_spec(variant.to_dict(), "again").hash == variant.hash


def test_missing_and_malformed_spec_files(tmp_path):
    with pytest.raises(SpecError, match="not found"):
        load_spec(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = ")
    with pytest.raises(SpecError, match="not valid TOML"):
        load_spec(bad)


def test_label_undetected_needs_missing_zero_and_leaves_existing_hashes_alone():
    with pytest.raises(SpecError, match='needs missing = "zero"'):
        make_spec({"name": "a", "rule": "derivative", "threshold": 0.02, "label_undetected": True}, "t")
    with pytest.raises(SpecError, match="true or false"):
        make_spec({"name": "a", "rule": "derivative", "threshold": 0.02, "missing": "zero", "label_undetected": 1}, "t")
    off = make_spec({"name": "a", "rule": "derivative", "threshold": 0.02, "missing": "zero", "label_undetected": False}, "t")
    assert off == make_spec({"name": "a", "rule": "derivative", "threshold": 0.02, "missing": "zero"}, "t")  # same hash too
    assert all("label_undetected" not in spec.to_dict() for spec in builtin_specs().values())
    lost = load_spec("configs/labels/ec_lost.toml")
    assert lost.label_undetected is True and lost.missing == "zero" and lost.hash != builtin_specs()["ec"].hash
