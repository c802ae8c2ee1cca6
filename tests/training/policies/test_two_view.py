"""Two views: the previous crop and move as input, trained from recorded neighbours; in replay, live and the env."""

import numpy as np
import pytest
import torch

from schemas.info import open_version
from schemas.samples import parse_key
from training import evaluate, replay, train
from training.crops.reader import shard_index
from training.fit.data import NO_PREVIOUS_P, DataSpec, batches, label_index, previous_cell
from training.net.model import TWO_VIEW_CHANNELS, HydraNet, ModelArgs, two_view_input
from training.policies.crop import ModelPolicy
from training.policies.moves import Context


def test_the_input_stacks_both_crops_and_the_move_and_falls_back_to_the_current_view():
    current, previous = torch.randn(2, 3, 8, 6), torch.randn(2, 3, 8, 6)
    x = two_view_input(current, previous, torch.tensor([[1, -1], [1, 1]]), torch.tensor([True, False]))
    assert x.shape == (2, TWO_VIEW_CHANNELS, 8, 6)
    assert torch.equal(x[0, 3:6], previous[0]) and torch.equal(x[1, 3:6], current[1])  # no previous view: the current one
    assert x[0, 6:, 0, 0].tolist() == [1, -1, 1] and x[1, 6:].abs().sum() == 0  # move and flag; nothing without one


@pytest.mark.parametrize("backbone", ["mobilenet_v3_small", "resnet18"])
def test_two_view_models_take_nine_channels(backbone):
    model = HydraNet(ModelArgs(backbone=backbone, depth=True, views=2)).eval()
    out = model(torch.randn(2, TWO_VIEW_CHANNELS, 64, 64))
    assert out["h"].shape == (2, 3) and out["depth"].shape == (2, 1, 64, 64)
    with pytest.raises(ValueError, match="views=3"):
        HydraNet(ModelArgs(backbone=backbone, views=3))


class Recorder(torch.nn.Module):
    """Stands in for a HydraNet: records its input, always moves right (h) and stays (v)."""

    args = ModelArgs(views=2)

    def forward(self, images):
        self.seen = images
        logits = torch.tensor([[0.0, 0.0, 5.0]]).repeat(len(images), 1)
        return {"h": logits, "v": logits.flip(1) * 0}


def test_the_live_policy_reads_the_previous_view_and_the_last_move(smoke_labelled):
    key = next(iter(label_index(open_version(smoke_labelled), "ec").targets))
    shards = shard_index([str(p) for p in open_version(smoke_labelled).shard_files("train") + open_version(smoke_labelled).shard_files("val")])
    crops = shards.read(key)
    model = Recorder()
    policy = ModelPolicy.wrap(model, (64, 48), 0.0, "cpu")
    assert policy.views == 2
    rng = np.random.default_rng(0)
    assert policy.decide(Context(crops, (0, 0), rng, look=None)) == (1, 0)
    assert model.seen.shape == (1, TWO_VIEW_CHANNELS, 64, 48) and model.seen[0, 8].abs().sum() == 0  # first step: no previous
    policy.decide(Context(crops, (-1, 1), rng, look=None, previous=crops))
    assert model.seen[0, 6:, 0, 0].tolist() == [-1, 1, 1]


@pytest.mark.slow
def test_samples_draw_a_recorded_neighbour_and_the_move_from_it(smoke_labelled):
    version = open_version(smoke_labelled)
    shards = shard_index([str(p) for p in version.shard_files("train")])
    key = next(k for k in shards.keys())
    draws = [previous_cell(key, shards, np.random.default_rng(seed)) for seed in range(300)]
    assert draws == [previous_cell(key, shards, np.random.default_rng(seed)) for seed in range(300)]  # from the seed only
    none = [d for d in draws if d[0] is None]
    assert abs(len(none) / 300 - NO_PREVIOUS_P) < 0.06 and all(move == (0, 0) for _, move in none)
    scene, gy, gx = parse_key(key)
    for previous, (dh, dv) in draws:
        if previous is not None:
            assert previous in shards and parse_key(previous) == (scene, gy - dv, gx - dh) and max(abs(dh), abs(dv)) <= 1
    index = label_index(version, "ec")
    spec = DataSpec(version, index, "train", 4, seed=1, augment=True, shuffle=True, input_size=(64, 48), views=2)
    batch = next(batches(spec, 0))
    assert batch["image"].shape == (4, TWO_VIEW_CHANNELS, 64, 48) and batch["depth"].shape == (4, 1, 64, 48)
    again = next(batches(spec, 0, workers=1))
    assert torch.equal(batch["image"], again["image"])  # worker processes draw the same neighbours


@pytest.mark.slow
def test_a_two_view_model_trains_replays_and_flies(smoke_labelled, tmp_path):
    assert train.main(["--labels", "ec", "--data", str(smoke_labelled), "--views", "2", "--backbone", "mobilenet_v3_small",
                       "--no-depth", "--input-size", "64", "48", "--max-steps", "2", "--batch-size", "4", "--out", str(tmp_path),
                       "--name", "tv", "--no-progress"]) == 0
    checkpoint = tmp_path / "tv" / "best.pt"
    assert replay.main(["--checkpoint", str(checkpoint), "--policies", "stay,model", "--out", str(tmp_path / "replay"),
                        "--no-progress"]) == 0
    text = (tmp_path / "replay" / "results.md").read_text()
    assert "| model |" in text and "regret: optimum" in text
    assert evaluate.main(["--checkpoint", str(checkpoint), "--episodes", "1", "--steps", "2", "--policies", "model,stay",
                          "--out", str(tmp_path / "eval"), "--no-progress"]) == 0
    assert "| model | +" in (tmp_path / "eval" / "results.md").read_text() or "| model | -" in (tmp_path / "eval" / "results.md").read_text()
