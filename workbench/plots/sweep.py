"""The figure of a sweep: each numeric result against the first varied parameter, one line per other combination."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["plot_sweep"]


def _number(value):
    if isinstance(value, bool) or value is None:
        return None
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if np.isfinite(value) else None


def plot_sweep(path, varied: list, rows: list, result_keys: list, max_panels: int = 4) -> None:
    """Write ``path`` (PNG) atomically; failed tasks are left out and counted in the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == "ok"]
    numeric = [k for k in result_keys if any(_number((r.get("result") or {}).get(k)) is not None for r in ok)]
    numeric = numeric[:max_panels] or ["(no numeric result)"]
    x_name = varied[0] if varied else None
    # A non-numeric first parameter (a clip path) is categorical: one tick per value, its last path part.
    categories = []
    if x_name and any(_number(r["params"].get(x_name)) is None for r in ok):
        for r in ok:
            value = str(r["params"].get(x_name))
            if value not in categories:
                categories.append(value)
    fig, axes = plt.subplots(1, len(numeric), figsize=(4.2 * len(numeric), 3.4), squeeze=False)
    for ax, key in zip(axes[0], numeric):
        groups: dict[str, list] = {}
        for index, row in enumerate(ok):
            label = ", ".join(f"{k}={row['params'].get(k)}" for k in varied[1:]) or "all"
            if categories:
                x = float(categories.index(str(row["params"].get(x_name))))
            else:
                number = _number(row["params"].get(x_name)) if x_name else None
                x = float(index) if number is None else number
            y = _number((row.get("result") or {}).get(key))
            if y is not None:
                groups.setdefault(label, []).append((x, y))
        for label, points in groups.items():
            points.sort()
            ax.plot(*zip(*points), "o-", label=label, ms=4)
        ax.set_xlabel(x_name or "task")
        if categories:
            ax.set_xticks(
                range(len(categories)), [c.replace("\\", "/").rsplit("/", 1)[-1] for c in categories], fontsize=7
            )
        ax.set_ylabel(key)
        if 0 < len(groups) <= 8:
            ax.legend(fontsize=7)
    failed = len(rows) - len(ok)
    fig.suptitle(f"{len(ok)} tasks ok" + (f", {failed} failed or missing (not shown)" if failed else ""), fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(temporary, dpi=110)
        os.replace(temporary, path)
    finally:
        plt.close(fig)
        if os.path.exists(temporary):
            os.unlink(temporary)
