"""The figure of ``studies.compare_ucr``: 1-NN test accuracy per dataset and method, beside the archive's figures."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["plot_accuracies"]

_LABELS = {
    "warped": "warped distance",
    "gdtw": "GDTW",
    "dtw": "DTW (full window)",
    "dtw_window": "DTW (learned window)",
    "euclidean": "Euclidean",
}


def plot_accuracies(datasets: dict, methods: Sequence[str], path: str | Path) -> None:
    """Grouped bars: ``datasets[name]["accuracy_" + method]`` (a fraction) per dataset; the archive's
    published figures (``datasets[name]["published"][method]``) as black ticks on their bars.  PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(datasets)
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.6 * len(names) + 2), 4.2))
    for k, method in enumerate(methods):
        values = [datasets[n].get(f"accuracy_{method}", np.nan) for n in names]
        offset = x - 0.4 + width * (k + 0.5)
        ax.bar(offset, values, width, label=_LABELS.get(method, method))
        for xi, n in zip(offset, names):
            published = datasets[n].get("published", {}).get(method)
            if published is not None:
                ax.plot([xi - width / 2, xi + width / 2], [published, published], color="black", lw=1.5)
    ax.plot([], [], color="black", lw=1.5, label="archive's published figure")
    ax.set_xticks(x, names, rotation=15)
    ax.set_ylabel("1-NN test accuracy")
    low = min(
        (
            datasets[n].get(f"accuracy_{m}", 1.0)
            for n in names
            for m in methods
            if datasets[n].get(f"accuracy_{m}") == datasets[n].get(f"accuracy_{m}")
        ),
        default=0.0,
    )
    ax.set_ylim(max(0.0, low - 0.1), 1.0)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("1-NN classification, whole test sets (UCR/UEA archives)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
