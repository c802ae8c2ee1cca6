"""PNG figures written atomically, with no timestamp in their metadata (equal data, equal bytes).

    from core.figures import pyplot, save_figure
    plt = pyplot()                     # matplotlib with the Agg backend, imported on first use
    fig, ax = plt.subplots(); ...; save_figure(fig, Path("figures/x.png"))
"""

from __future__ import annotations

from pathlib import Path

from core.files import atomic_path


def pyplot():
    """matplotlib.pyplot on the headless Agg backend (imported here, on first use: it is slow to import)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", metadata={"Software": None})
    pyplot().close(fig)
    return path
