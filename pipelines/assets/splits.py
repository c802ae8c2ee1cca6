"""Train/val asset pools, disjoint in humans (whole identity groups) and in objects.

    from pipelines.assets.splits import split_assets
    pools = split_assets(gallery.identity, object_ids, config.splits, seed=0)
    pools.humans["val"], pools.objects["train"], pools.check()

`test` scenes draw from the held-out (val) pools: no split shares an asset with train.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import UserError
from core.seeds import ASSET_SPLIT
from pipelines.sections import SplitSection


class SplitError(UserError, ValueError):
    """The asset pools cannot be split as configured."""


@dataclass(frozen=True)
class AssetPools:
    humans: dict[str, list[int]]
    objects: dict[str, list[str]]
    identity: dict[int, int]

    def check(self) -> dict:
        """Verify disjointness (humans, identity groups, objects); return the result for info.json."""
        train_h, val_h = set(self.humans["train"]), set(self.humans["val"])
        train_g = {self.identity[h] for h in train_h}
        val_g = {self.identity[h] for h in val_h}
        result = {
            "humans_disjoint": not (train_h & val_h),
            "identities_disjoint": not (train_g & val_g),
            "objects_disjoint": not (set(self.objects["train"]) & set(self.objects["val"])),
        }
        if not all(result.values()):
            raise SplitError(f"train/val asset pools overlap: {result}")
        return result

    def for_split(self, split: str) -> tuple[list[int], list[str]]:
        pool = "train" if split == "train" else "val"
        return self.humans[pool], self.objects[pool]

    def to_dict(self) -> dict:
        groups: dict[int, list[int]] = {}
        for human, group in sorted(self.identity.items()):
            groups.setdefault(group, []).append(human)
        return {
            "humans": self.humans,
            "objects": self.objects,
            "identity_groups": [members for members in groups.values() if len(members) > 1],
        }


def split_assets(identity: dict[int, int], object_ids: list[str], config: SplitSection, seed: int) -> AssetPools:
    rng = np.random.default_rng([seed, ASSET_SPLIT])
    groups: dict[int, list[int]] = {}
    for human, group in sorted(identity.items()):
        groups.setdefault(group, []).append(human)
    order = [list(groups)[i] for i in rng.permutation(len(groups))]
    val_humans: list[int] = []
    for group in order:
        if len(val_humans) >= config.val_humans:
            break
        val_humans.extend(groups[group])
    train_humans = sorted(h for h in identity if h not in set(val_humans))
    if not train_humans and config.train_scenes:
        raise SplitError(f"splits.val_humans={config.val_humans} leaves no human for training (pack has {len(identity)})")
    objects = sorted(object_ids)
    if not objects:  # the scenario's occluders are people of the split itself
        pools = AssetPools({"train": train_humans, "val": sorted(val_humans)}, {"train": [], "val": []}, dict(identity))
        pools.check()
        return pools
    if config.val_objects >= len(objects):
        raise SplitError(f"splits.val_objects={config.val_objects} leaves no object for training (pool has {len(objects)}); lower it or run `make assets`")
    shuffled = [objects[i] for i in rng.permutation(len(objects))]
    pools = AssetPools(
        humans={"train": train_humans, "val": sorted(val_humans)},
        objects={"train": sorted(shuffled[config.val_objects:]), "val": sorted(shuffled[:config.val_objects])},
        identity=dict(identity),
    )
    pools.check()
    return pools
