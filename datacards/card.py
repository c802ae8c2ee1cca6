"""Dataset card (README.md) of a dataset version, Hugging Face style, from info.json and schemas/.

    from datacards.card import write_card
    path = write_card(open_version("data/default/latest"))   # figures too; idempotent

The YAML front matter (configs, dataset_info.features) is generated from the files of
the version and the schemas in `schemas/tables.py`, never typed by hand; the card is
regenerated whole, never appended to.
"""

from __future__ import annotations

from pathlib import Path
from string import Template

import datasets
import pyarrow.parquet as pq
import yaml

from core.files import write_text_atomic
from datacards.figures import card_figures
from datacards.images import write_image_mirror
from datacards.sections import assets_section, made_table, schema_section, splits_section, statistics_section
from datacards.viewer import SCENES_PER_SPLIT, write_viewer
from schemas.info import CARD_FILE, FIGURES_DIR, IMAGES_DIR, LABELS_FILE, SCENES_FILE, SCORES_DIR, VIEWER_DIR, DatasetVersion
from schemas.tables import IMAGES, SCORES

TEMPLATE = Path(__file__).resolve().parent / "template.md"
HF_SPLITS = {"train": "train", "val": "validation", "test": "test"}
TASKS = ["image-classification", "depth-estimation"]
TAGS = ["active-perception", "face-recognition", "occlusion", "synthetic", "simulation", "mujoco", "drone", "webdataset"]


def size_category(n: int) -> str:
    for bound, name in ((1_000, "n<1K"), (10_000, "1K<n<10K"), (100_000, "10K<n<100K"), (1_000_000, "100K<n<1M"), (10_000_000, "1M<n<10M")):
        if n < bound:
            return name
    return "10M<n<100M"


def _features_yaml(schema) -> list:
    return datasets.Features.from_arrow_schema(schema.remove_metadata())._to_yaml_list()


def _image_features() -> list:
    features = datasets.Features.from_arrow_schema(IMAGES.schema.remove_metadata())
    features["face"], features["depth"] = datasets.Image(), datasets.Image()
    return features._to_yaml_list()


def configs_and_info(version: DatasetVersion) -> tuple[list[dict], list[dict]]:
    """`configs` (data_files per split) and `dataset_info` (features, split sizes) of the card."""
    splits = sorted({p.name.split("-")[0] for p in version.scores_files()}, key=list(HF_SPLITS).index)
    rows = {f.path: f.rows if f.rows is not None else f.samples or 0 for f in version.info.files}
    configs, infos = [], []

    def add(name: str, files: dict[str, str], features: list, sizes: dict[str, int], default: bool = False) -> None:
        config = {"config_name": name, "data_files": [{"split": s, "path": p} for s, p in files.items()]}
        if default:
            config["default"] = True
        configs.append(config)
        split_info = [{"name": s, "num_bytes": sum(p.stat().st_size for p in version.path.glob(files[s])), "num_examples": int(n)}
                      for s, n in sizes.items()]
        infos.append({"config_name": name, "features": features, "splits": split_info})

    add("scores", {HF_SPLITS[s]: f"{SCORES_DIR}/{s}-*.parquet" for s in splits}, _features_yaml(SCORES.schema),
        {HF_SPLITS[s]: sum(n for p, n in rows.items() if p.startswith(f"{SCORES_DIR}/{s}-")) for s in splits}, default=True)
    add("scenes", {"full": SCENES_FILE}, _features_yaml(pq.read_schema(version.file(SCENES_FILE))),
        {"full": rows.get(SCENES_FILE, 0)})
    if version.file(LABELS_FILE).exists():
        add("labels", {"full": LABELS_FILE}, _features_yaml(pq.read_schema(version.file(LABELS_FILE))),
            {"full": rows.get(LABELS_FILE, 0)})
    image_splits = [s for s in splits if list(version.path.glob(f"{IMAGES_DIR}/{s}-*.parquet"))]
    if image_splits:
        add("images", {HF_SPLITS[s]: f"{IMAGES_DIR}/{s}-*.parquet" for s in image_splits}, _image_features(),
            {HF_SPLITS[s]: sum(n for p, n in rows.items() if p.startswith(f"{IMAGES_DIR}/{s}-")) for s in image_splits})
    return configs, infos


def research_only(info) -> bool:
    """True unless the humans' source says it may be published (versions made before it said so: the pack)."""
    return not info.assets.humans.publishable


def licence_note(info) -> str:
    humans = info.assets.humans
    if research_only(info):
        return (humans.license.removeprefix("research-only: ").capitalize()
                + ". `make publish` pushes it only with `RESEARCH_ONLY=1`.")
    return ("Humans: " + humans.license.removeprefix("open: ") + ". Occluders: the licence of each source "
            "(table under Assets). Keep those notices when you redistribute.")


def humans_limitations(info, duplicates: str) -> str:
    """The card's limitation bullets on the people in the scenes, for the source they come from."""
    humans = info.assets.humans
    if humans.source == "anny":
        return (f"- **Synthetic faces.** {humans.count} generated anny identities (MakeHuman mesh) with painted skin,\n"
                "  eyes, brows, lips and hair and baked shading, rendered with one lighting set-up and a plain backdrop;\n"
                "  they have no hair volume, beards, glasses or expressions, and real faces, skin and lighting vary far\n"
                "  more. Scores do not transfer one to one to real cameras.\n"
                "- **Identities.** Faces are drawn from one shape model: different identities lie closer together\n"
                "  in descriptor space than the thesis pack's (docs/humans.md), so rank-1 accuracy here says little\n"
                "  about open-set recognition.")
    return ("- **Synthetic faces.** 33 MakeHuman characters rendered without shadows, with one\n"
            "  lighting set-up and a plain backdrop; real faces, skin, make-up, expressions and\n"
            "  lighting vary far more. Scores do not transfer one to one to real cameras.\n"
            f"- **Few identities, near-duplicates.** Characters {duplicates} share one face and\n"
            "  are treated as one identity; the identity pool is small, so rank-1 accuracy is\n"
            "  optimistic compared with open-set recognition.")


def licence_limitation(info) -> str:
    if research_only(info):
        return ("- **Research-only assets.** See *Assets and licences*: the human pack carries no\n"
                "  licence file, so the data may not be redistributed for other purposes.")
    return ("- **Licences.** Open, but mixed: each occluder source keeps its own licence (*Assets and\n"
            "  licences*); keep the notices when you redistribute.")


def front_matter(version: DatasetVersion) -> dict:
    info = version.info
    configs, infos = configs_and_info(version)
    return {
        "pretty_name": f"activeface {info.name} {info.version}",
        "license": "other",
        "license_name": "research-only" if research_only(info) else "open-mixed",
        "license_details": info.assets.humans.license,
        "task_categories": TASKS,
        "tags": TAGS,
        "size_categories": [size_category(info.counts.cells)],
        "configs": configs,
        "dataset_info": infos,
    }


def render_card(version: DatasetVersion, figures: list[Path]) -> str:
    info = version.info
    grid = info.grid
    groups = info.splits.duplicates.get("groups", [])
    values = {
        "front_matter": yaml.safe_dump(front_matter(version), sort_keys=False, allow_unicode=True, width=120).strip(),
        "pretty_name": f"activeface {info.name} {info.version}",
        "summary": (f"{info.counts.scenes} simulated scenes, {info.counts.cells:,} grid cells "
                    f"({info.counts.detected:,} with a detected face, one WebDataset sample each)."
                    + no_train_warning(info)),
        "license_title": "research-only" if research_only(info) else "open (per source below; publishable)",
        "license_note": licence_note(info),
        "grid_desc": f"{grid.cols}x{grid.rows} ({grid.spacing * 100:g} cm spacing, {grid.distance:g} m from the face, aim: {grid.aim})",
        "made_table": made_table(info),
        "config_yaml": yaml.safe_dump(info.config, sort_keys=True, default_flow_style=None, width=100).strip(),
        "assets": assets_section(info),
        "splits": splits_section(info),
        "schema": schema_section(version),
        "statistics": statistics_section(version),
        "viewer": (f"Open [{VIEWER_DIR}/index.html]({VIEWER_DIR}/index.html) in a browser (from the file system, no server): "
                   "a page per scene with its score grid, label moves and the crops of every cell."
                   if version.file(f"{VIEWER_DIR}/index.html").is_file() else "(no viewer: `make card` writes one)"),
        "figures": "\n\n".join(f"![{p.stem}]({FIGURES_DIR}/{p.name})" for p in figures) or "(no figures)",
        "humans_limitations": humans_limitations(info, ", ".join("/".join(str(h) for h in g) for g in groups) or "(none found)"),
        "licence_limitation": licence_limitation(info),
        "load_path": str(version.path),
        "code_version": info.code_version,
        "codebase_version": info.codebase_version,
    }
    return Template(TEMPLATE.read_text()).substitute(values)


def no_train_warning(info) -> str:
    """A loud line for a version that cannot train a policy (splits.train_scenes = 0)."""
    if info.counts.scenes_by_split.get("train", 0):
        return ""
    return ("\n\n> **WARNING: this version has no train scenes** (`splits.train_scenes = 0`): it serves replay, evaluation "
            "and labels, but `activeface-train` refuses it. Sweep with train scenes to train a policy.")


def write_card(version: DatasetVersion, figures: bool = True, images: bool = True, viewer_scenes: int = SCENES_PER_SPLIT) -> Path:
    """Write README.md (and, unless disabled, figures, the images/ Parquet mirror of the shards and the
    viewer's pages for `viewer_scenes` scenes per split; 0: no viewer)."""
    if images:
        write_image_mirror(version)
    paths = card_figures(version) if figures else sorted(version.file(FIGURES_DIR).glob("*.png"))
    if viewer_scenes:
        write_viewer(version, viewer_scenes)
    text = render_card(version, paths)
    path = version.file(CARD_FILE)
    write_text_atomic(path, text)
    return path


def split_front_matter(text: str, source: str = CARD_FILE) -> tuple[dict, str]:
    """(YAML front matter, body) of a card; ValueError if it has none."""
    if not text.startswith("---\n") or "\n---\n" not in text[4:]:
        raise ValueError(f"{source}: no YAML front matter (the card must start with '---')")
    head, body = text[4:].split("\n---\n", 1)
    data = yaml.safe_load(head)
    if not isinstance(data, dict):
        raise ValueError(f"{source}: the front matter is not a YAML mapping")
    return data, body

