"""The last move's stay margin: what it is added to, and when it may be tuned."""

from __future__ import annotations

import pytest
import torch

from labelers.plan import MOVES


def test_margin_holdout_is_refused_where_no_margin_is_tuned():
    from training.trial.settings import TrialArgs, TrialError, TrialSettings

    left = TrialArgs(inputs=("rgb", "left"))
    assert TrialSettings("d", "o", args=left, last_margin=True, margin_holdout=5).margin_holdout == 5
    with pytest.raises(TrialError, match="add --last-margin"):
        TrialSettings("d", "o", args=left, margin_holdout=5)
    with pytest.raises(TrialError, match="does not take"):  # it would drop train scenes for nothing
        TrialSettings("d", "o", args=TrialArgs(inputs=("rgb",)), last_margin=True, margin_holdout=5)


def test_the_stay_margin_is_added_to_stay_s_output_only():
    from training.trial.net import STAY, with_stay_margin

    assert tuple(MOVES[STAY]) == (0, 0)
    out = torch.zeros((2, 9))
    out[:, 4] = 0.5
    raised = with_stay_margin(out, 1.0)
    assert raised[:, STAY].tolist() == [1.0, 1.0] and raised[:, 4].tolist() == [0.5, 0.5] and out[:, STAY].tolist() == [0.0, 0.0]
    assert with_stay_margin(out, 0.0) is out
