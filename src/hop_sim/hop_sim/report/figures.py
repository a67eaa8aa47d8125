"""Figure helpers of the study report: one matplotlib figure (no pyplot state), saved as PNG
and SVG into ``figures/``, linked from ``report.md`` by a path relative to it."""

from __future__ import annotations

import pathlib


def figure(nrows: int = 1, ncols: int = 1, size=(6.4, 4.4)):
    """A constrained-layout figure and its ``nrows`` x ``ncols`` axes (always a 2-d array)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def save(fig, folder: pathlib.Path, stem: str) -> list[str]:
    """Write ``folder/stem.png`` (150 dpi) and ``folder/stem.svg``; their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for suffix in ("png", "svg"):
        path = folder / f"{stem}.{suffix}"
        fig.savefig(path, dpi=150)
        paths.append(str(path))
    return paths


def rel(path: str) -> str:
    """A figure's path as the report (in the output folder, beside ``figures/``) links it."""
    return f"figures/{pathlib.Path(path).name}"
