"""What a learned policy may read, and what it may not: the one declaration of policy inputs.

    from schemas.inputs import check_policy_inputs, CROP_INPUTS, CELL_FEATURES, PRIVILEGED
    check_policy_inputs(["rgb", "depth", "det_confidence"])      # fine
    check_policy_inputs(["rgb", "depth", "cell"])                 # the crops and every cell feature
    check_policy_inputs(["rgb", "depth", "cell", "left"])         # ... and the moves left in the episode
    check_policy_inputs(["rgb", "true_score"])                    # InputError: privileged

A drone has its camera (the RGB and depth crops), its own face pipeline's outputs at the
cell where it is, and its own clock (the moves left in its budget). It does not have ground truth: who the person is, how well the true
identity matches, how much of the face is hidden, or any other cell's anything. Every
column of the scores table is classified here once (a test checks that none is left out),
so a new column has to be declared before a policy can read it.
"""

from __future__ import annotations

from core.errors import UserError

CROP_INPUTS = {
    "rgb": "the face crop (face.jpg), as the drone's camera sees it",
    "depth": "the depth crop (depth.png): the sensor the parallax rule reads",
}

# Columns of the scores table that the face pipeline computes at the drone's own cell, without ground truth
# (missing where no face was detected: the input builder fills 0 there and `detected` says so).
CELL_FEATURES = {
    "detected": "the detector found a face near the projected face centre",
    "det_confidence": "detector score of the chosen detection",
    "box_x0": "face box left, as a fraction of the frame width",
    "box_y0": "face box top, as a fraction of the frame height",
    "box_x1": "face box right, as a fraction of the frame width",
    "box_y1": "face box bottom, as a fraction of the frame height",
    "distance": "distance to the nearest gallery embedding (whoever it belongs to)",
    "score": "exp(-distance): the thesis score of the nearest gallery embedding",
}

# What the drone knows of its own episode, not of the scene.
EPISODE_INPUTS = {
    "left": "the moves left in the episode's budget (the drone's own clock): a walk of fixed length ends differently",
}

# Ground truth, or facts a drone cannot have: a policy that read them would be an oracle.
PRIVILEGED = {
    "true_distance": "distance to the true identity's gallery views: needs the true identity",
    "true_score": "exp(-true_distance): needs the true identity",
    "correct": "whether rank-1 is the true identity: needs the true identity",
    "nearest_id": "only meaningful compared with the true identity",
    "occlusion": "ground-truth fraction of face pixels hidden (from segmentation)",
    "face_pixels": "ground-truth count of face pixels in view (from segmentation)",
    "gx": "the cell's place on the recorded grid (live starts are not on it)",
    "gy": "the cell's place on the recorded grid (live starts are not on it)",
    "offset_h": "the offset from the face-aligned grid centre (needs the face's true position)",
    "offset_v": "the offset from the face-aligned grid centre (needs the face's true position)",
    "cam_x": "world position of the camera (needs the world frame of the scene)",
    "cam_y": "world position of the camera (needs the world frame of the scene)",
    "cam_z": "world position of the camera (needs the world frame of the scene)",
    "identity": "who the person is",
    "human_id": "who the person is",
    "other_cells": "any other cell's view, score or label: only the grid's recorder has them",
}

# what the trial recipe and `activeface-trial` read by default: the measured winner (docs/results.md, issue 31)
DEFAULT_POLICY_INPUTS = ("rgb", "depth", "cell", "left")

BOOKKEEPING = {"scene_id", "key"}  # columns of the scores table that are no input of any kind


class InputError(UserError, ValueError):
    """A policy was asked to read an input it must not, or one that does not exist."""


CELL = "cell"  # shorthand for every CELL_FEATURES name, in their order


def check_policy_inputs(names) -> tuple[str, ...]:
    """The names, checked: each a crop, a cell feature (`cell`: all of them) or an episode input. A privileged name is
    refused saying why."""
    names = tuple(n for name in names for n in (CELL_FEATURES if name == CELL else (name,)))
    allowed = f"{sorted(CROP_INPUTS)}, {sorted(CELL_FEATURES)} and {sorted(EPISODE_INPUTS)}"
    if not names:
        raise InputError(f"a policy reads no input; name at least one of {allowed}")
    for name in names:
        if name in PRIVILEGED:
            raise InputError(f"policy input {name!r} is privileged ({PRIVILEGED[name]}); a policy may read {allowed}")
        if name not in CROP_INPUTS and name not in CELL_FEATURES and name not in EPISODE_INPUTS:
            raise InputError(f"unknown policy input {name!r}; choose from {allowed}")
    if len(set(names)) != len(names):
        raise InputError(f"policy inputs {list(names)} name one input twice")
    return names
