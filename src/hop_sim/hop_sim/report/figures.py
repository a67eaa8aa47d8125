"""Figure helpers of the study report: one matplotlib figure (no pyplot state), saved as PNG
and SVG into ``figures/``, linked from ``report.md`` by a path relative to it, and captioned
with the study, the part and the parameters its rows were run with."""

from __future__ import annotations

import math
import pathlib
import textwrap

from hop_sim import files
from hop_sim.config import is_number, unit_of
from hop_sim.report.part import terrain_label

#: What every caption states beside the keys the part's runs set (their values in its rows).
CAPTION_KEYS = ("contact.friction_mu", "brake.beta_rad_s2", "brake.t_c_s")
#: The paper's symbols for the keys a caption states (any other key goes by its name).
SYMBOLS = {"contact.friction_mu": "mu", "brake.beta_rad_s2": "beta", "brake.t_c_s": "t_c",
           "contact.youngs_modulus_pa": "E", "brake.omega_f0_rad_s": "omega_f0"}
#: Keys the caption's terrain and start clauses state.
_PLACE_KEYS = {"terrain.preset", "terrain.seed", "start.x_m", "start.y_m", "start.yaw_rad"}
CAPTION_FONTSIZE = 8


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
        files.save_figure(fig, path, dpi=150)
        paths.append(str(path))
    return paths


def rel(path: str) -> str:
    """A figure's path as the report (in the output folder, beside ``figures/``) links it."""
    return f"figures/{pathlib.Path(path).name}"


def quantity(key: str, value) -> str:
    """``key``'s value as a caption states it: ``mu = 0.75``, ``t_c = 0.05 s``; a list of values
    as their range and count."""
    name = SYMBOLS.get(key, key)
    unit = f" {unit_of(key)}" if unit_of(key) else ""
    values = sorted(set(value)) if isinstance(value, (list, tuple, set)) else [value]
    if len(values) == 1:
        return f"{name} = {values[0]:g}{unit}" if is_number(values[0]) else f"{name} = {values[0]}"
    if all(is_number(v) for v in values):
        return f"{name} = {values[0]:g}-{values[-1]:g}{unit} ({len(values)} values)"
    return f"{name} = {', '.join(str(v) for v in values)}"


def caption(fig, part, rows: list[dict], *, title: str = "", keys=CAPTION_KEYS, extra=(),
            fontsize: float = CAPTION_FONTSIZE) -> str:
    """Name the study, the part and its parameters above the figure's axes (``fig.suptitle``):
    ``title`` if given, then the study and part, the terrains, terrain seeds and starts, the
    values in ``rows`` of ``keys`` and of every other key the part's runs set, and ``extra``
    (clauses as text), wrapped to the figure's width. Returns the caption."""
    first = rows[0] if rows else {"study": "?", "config": {}, "overrides": {}}
    seeds = ", ".join(f"{s}" for s in part.seeds)
    clauses = [f"terrains {', '.join(terrain_label(t) for t in part.terrains)}",
               f"terrain seed{'s' if len(part.seeds) > 1 else ''} {seeds}", _starts(part, first["config"])]
    set_keys = [k for r in rows for k in r["overrides"] if k not in _PLACE_KEYS]
    for key in dict.fromkeys([*keys, *set_keys]):
        values = [r["config"][key] for r in rows if key in r["config"]]
        if values:
            clauses.append(quantity(key, values))
    clauses += list(extra)
    width = int(fig.get_figwidth() * 120 / fontsize)
    lines = [title] if title else []
    lines.append(f"study {first['study']}, part {part.name} ({part.analysis} analysis, {len(rows)} successful runs)")
    lines += _wrap(clauses, width)
    text = "\n".join(lines)
    fig.suptitle(text, fontsize=fontsize)
    return text


def _wrap(clauses: list[str], width: int) -> list[str]:
    """``clauses`` joined by "; " into lines of at most ``width`` characters, broken between
    clauses (inside one only where it is longer than a line)."""
    lines: list[str] = []
    for clause in clauses:
        if lines and len(lines[-1]) + 2 + len(clause) <= width:
            lines[-1] += f"; {clause}"
        else:
            if lines:
                lines[-1] += ";"
            lines += textwrap.wrap(clause, width, break_on_hyphens=False)
    return lines


def _starts(part, cfg: dict) -> str:
    positions = part.positions
    if positions.random:
        return f"{positions.random} random starts per terrain and seed (position seed {positions.seed})"
    if positions.points:
        return f"{len(positions.points)} starts per terrain and seed"
    x, y = cfg.get("start.x_m", 0.0), cfg.get("start.y_m", 0.0)
    return "start at the terrain origin" if x == 0.0 and y == 0.0 else f"start at ({x:g}, {y:g}) m"


def terrain_axis(labels) -> str:
    """The label of an axis of terrain names (``terrain_label``'s)."""
    return "terrain (rock-size bin, cm)" if any("cm" in label for label in labels) else "terrain"


def plain_log_ticks(axis) -> None:
    """Tick labels of a log-scaled x axis as plain numbers (``1``, ``10``), not powers of ten,
    and on an axis spanning less than 1.5 decades the minor ticks at 2 and 5 times one too."""
    from matplotlib.ticker import FuncFormatter

    def minor(value: float, _) -> str:
        low, high = axis.get_xlim()
        mantissa = round(value / 10.0 ** math.floor(math.log10(value)))
        return f"{value:g}" if math.log10(high / low) < 1.5 and mantissa in (2, 5) else ""

    axis.xaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axis.xaxis.set_minor_formatter(FuncFormatter(minor))


def box_legend_handles(whis: float, median_color: str = "C1"):
    """Proxy artists naming what matplotlib's box plots draw: the median, the box (Q1 to Q3),
    the whiskers (to the last values within ``whis`` IQR of the box) and the points beyond."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [Line2D([], [], color=median_color, label="median"),
            Patch(facecolor="none", edgecolor="k", label="box: Q1 to Q3"),
            Line2D([], [], color="k", marker="|", ls="", ms=10, label=f"whiskers: within {whis:g} IQR of the box"),
            Line2D([], [], color="k", marker="o", ls="", mfc="none", label="beyond the whiskers")]
