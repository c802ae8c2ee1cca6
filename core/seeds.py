"""Seed streams: every random draw is `rng([seed, STREAM, ...])`, and each stream's number is named here once.

    from core.seeds import SCENE
    state = np.random.SeedSequence([dataset_seed, SCENE, scene_id])

The numbers are part of every dataset version and evaluation (a changed number changes the draws), so
they never change; a new draw takes a new name. Streams of different seeds may share a number.
"""

# of the dataset seed (dataset.seed)
ASSET_SPLIT = 1  # which humans and objects are train and val (pipelines/assets/splits.py)
SCENE = 2  # each scene's placement: human, occluder, lighting (pipelines/sweep.py)

# of a scenario pack's seed
URBAN_PROPS = 3  # the urban props (pipelines/assets/scenarios.py)

# of the generated humans' seed (humans.seed)
HUMAN_SHAPE = 7  # each generated identity's shape, skin and face (pipelines/assets/generated.py)

# of an evaluation's seed (activeface-eval --seed) and its episodes' seeds
EPISODE = 4  # each episode's placement (training/live/episodes.py)
POLICY = 5  # a policy's own draws in an episode (the random policy)
REDRAW = 6  # each redrawn placement until the start shows a face

# of a training seed
PREVIOUS_VIEW = 7  # two views: which neighbour a sample is shown with, from its augmentation seed (training/fit/data.py)
PREVIOUS_VIEW_PLAIN = 8  # the same without augmentation, from the training seed and the sample's cell
TRIAL_ORDER = 11  # a trial's sample order per epoch (training/trial/fit.py)
TRIAL_VISITS = 12  # the on-policy states a trial iteration adds
TRIAL_HOLDOUT = 13  # the train scenes a trial holds out to tune the last move's stay margin on (--margin-holdout)
RL_HOLDOUT = 14  # the train scenes an RL run holds out to select on (training/rl)
RL_ORDER = 15  # the train scenes each RL update draws
