"""Training batches: worker processes give one process's batches, and an epoch resumes exactly."""

import pytest
import torch

from training.fit.data import DataSpec, batches, label_index


@pytest.mark.slow
def test_worker_processes_give_the_batches_of_one_process(smoke_labelled):
    from schemas.info import open_version

    version = open_version(smoke_labelled)
    spec = DataSpec(version, label_index(version, "ec"), "train", 3, seed=4, augment=True, shuffle=True, input_size=(80, 64))
    one = list(batches(spec, epoch=1))
    two = list(batches(spec, epoch=1, workers=2))
    assert len(one) == len(two) > 1
    for a, b in zip(one, two):
        assert a["key"] == b["key"]
        for k in ("image", "depth", "h", "v"):
            assert torch.equal(a[k], b[k]), k
    resumed = list(batches(spec, epoch=1, skip_batches=1, workers=1))
    assert [b["key"] for b in resumed] == [b["key"] for b in one[1:]] and torch.equal(resumed[0]["image"], one[1]["image"])
    other_epoch = next(batches(spec, epoch=2))
    assert other_epoch["key"] != one[0]["key"] or not torch.equal(other_epoch["image"], one[0]["image"])
