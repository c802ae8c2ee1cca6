"""The data versions' settings: what `dataset.version` selects for the keys a config leaves out.

    from pipelines.versions import settings_for
    settings_for("1.0.0")[("camera", "cull")]     # False: a 1.0 config renders the whole human
    settings_for("1.1.0")[("face", "occlusion")]  # "depth": 1.1 measures occlusion in one pass

A config names its data version (`[dataset] version`); every key below that it does not set takes
that version's value, so a 1.0 config (or a version's stored config, which sets every key it had)
sweeps the 1.0 data, byte for byte, and its version id is unchanged. Version 1.1 (issue 42) is
the same method at less worker cost per cell (1.26x on 2 CPU cores, measured against 1.0 in
docs/benchmarks.md, "Data version 1.1"):

- camera.cull: only the human's triangles a grid window can see are drawn (pipelines/sim/culling.py);
- face.roi_scale 1.5: the detector's window is the smallest that holds every detector box measured;
- face.occlusion "depth": the face mask is drawn once and compared with the colour frame's depth,
  instead of a second pass with the occluders (pipelines/sim/render.py);
- face.pyramid "geometry": the detector scans only the pyramid levels that can hold a face of the
  size the geometry gives (pipelines/face/backends.py);
- face.fast_png: depth.png at zlib level 4 (the same pixels).

The section dataclasses (pipelines/sections.py) default to the newest version's values.
"""

from __future__ import annotations

from typing import Any

Key = tuple[str, str]  # (section, key)

# Keys added after 1.0, with the value that leaves the data as 1.0 made it: left out of the recipe at
# that value, so that the ids of versions made before the key existed stay valid.
ADDED_LATER: dict[Key, Any] = {
    ("face", "undetected_crops"): False,
    ("camera", "cull"): False,
    ("face", "fast_png"): False,
    ("face", "occlusion"): "passes",
    ("face", "pyramid"): "all",
}

SETTINGS: dict[str, dict[Key, Any]] = {
    "1.0": {("camera", "cull"): False, ("face", "roi_scale"): 1.8, ("face", "occlusion"): "passes", ("face", "pyramid"): "all",
            ("face", "fast_png"): False},
    "1.1": {("camera", "cull"): True, ("face", "roi_scale"): 1.5, ("face", "occlusion"): "depth", ("face", "pyramid"): "geometry",
            ("face", "fast_png"): True},
}
LATEST = "1.1.0"


def series(version: str) -> str:
    """The settings a semantic version selects: the newest of SETTINGS not newer than it ('1.0.3' -> '1.0',
    '1.2.0' or '2.0.0' -> '1.1', '0.9.0' -> '1.0'); text that is no version selects the newest (validation names it)."""
    try:
        wanted = tuple(int(p) for p in str(version).split(".")[:2])
    except ValueError:
        return max(SETTINGS, key=_key)
    older = [s for s in SETTINGS if _key(s) <= wanted]
    return max(older, key=_key) if older else min(SETTINGS, key=_key)


def _key(name: str) -> tuple[int, ...]:
    return tuple(int(p) for p in name.split("."))


def settings_for(version: str) -> dict[Key, Any]:
    """The settings of data version `version` (see series)."""
    return SETTINGS[series(version)]


def with_version_defaults(data: dict[str, Any], default_version: str = LATEST) -> dict[str, Any]:
    """`data` (a config as nested dicts, changed in place) with every key of its version's settings that it leaves out."""
    version = (data.get("dataset") or {}).get("version", default_version)
    for (section, key), value in settings_for(version).items():
        node = data.setdefault(section, {})
        if isinstance(node, dict):  # a non-table section is the config builder's error to report
            node.setdefault(key, value)
    return data
