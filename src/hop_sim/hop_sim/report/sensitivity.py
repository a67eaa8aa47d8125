"""``analysis: sensitivity`` (issue 18): how much of a take-off is the spot, how much what the
paper's text does not fix, and which spots are fragile.

A part's runs are, per terrain and spot, the configured take-off (pose 0, model 0) and every
pose draw with every model draw (``study.spec``). What it reports:

- **The variance decomposition** of v_h and theta_h (``report.variance``) per terrain and over
  all terrains: shares of the sum of squares for terrain, spot, pose within spot, model
  (the model draws' main effect with their interactions with terrain and spot) and model x pose.
  Only spots whose every perturbed run took off enter it (a balanced design); over all
  terrains, the first ``k`` such spots of each terrain, ``k`` the fewest any terrain has.
- **Position against size, with the model's uncertainty in**: the paper's conclusion that the
  position explains more of v_h than the rock size (its eta^2 = 0.208) holds here if the
  spots' share exceeds the terrains', both now shares of a total that includes the model parts.
- **The trial hop's k at the same spot** (``summary``, over two sensitivity parts at the same
  spots and different brake rates): whether k = v_h / beta of the configured take-off at the
  higher beta lies inside the band of k over the perturbed take-offs at the lower one (the
  control strategy's trial hop), spot by spot.
- **Fragile spots**: a spot whose perturbed take-offs' 5-95 % band of v_h (numpy's linear
  quantiles over its poses x models) is wider than ``FRAGILE_WIDTH`` of its configured v_h;
  tabulated by what holds the rover at the configured start (``sim.support``: the weakest
  contact feature, the rocks touched, the tilt).
"""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np

from hop_sim.report.figures import caption, figure, save, rel, terrain_axis
from hop_sim.report.part import PartReport, rock_size_cm, terrain_label
from hop_sim.report.variance import Decomposition, decompose
from hop_sim.sim.uncertainty import Band

#: A spot is fragile when its v_h band (5-95 %) is wider than this fraction of its configured v_h.
FRAGILE_WIDTH = 0.10
QUANTITIES = {"v_h": ("v_h_m_s", "v_h (m/s)", 1.0), "theta_h": ("theta_h_rad", "theta_h (deg)", 180.0 / math.pi)}
#: The parts as the report groups them (``report.variance.PARTS``).
GROUPS = {"terrain": ("terrain",), "spot": ("spot",), "pose": ("pose",),
          "model": ("model", "model_x_terrain", "model_x_spot"), "model x pose": ("model_x_pose",)}


def _spots(part, rows: list[dict]) -> dict[str, list[dict[str, Any]]]:
    """Per terrain (flat ground first, then in rock-size order), its spots in spot order: the
    ``nominal`` row, the ``grid`` of poses x models rows (None where a run gave no take-off)
    and whether it is ``complete``."""
    poses, models = part.perturb.poses, part.perturb.models
    by_spot: dict[tuple, dict] = {}
    for r in rows:
        by_spot.setdefault((r["terrain"], r["terrain_seed"], r["spot"]), {})[(r["pose"], r["model"])] = r
    out: dict[str, list[dict[str, Any]]] = {}
    for (preset, seed, spot), cells in sorted(by_spot.items(), key=lambda kv: kv[0][1:]):
        grid = [[cells.get((p, m)) for m in range(1, models + 1)] for p in range(1, poses + 1)]
        complete = (0, 0) in cells and all(c is not None for row in grid for c in row)
        out.setdefault(preset, []).append({"seed": seed, "spot": spot, "nominal": cells.get((0, 0)), "grid": grid,
                                           "complete": complete})
    def size(spots: list[dict]) -> float:
        nominal = next((s["nominal"] for s in spots if s["nominal"]), None)
        return (rock_size_cm(nominal["config"]) or 0.0) if nominal else 0.0
    return dict(sorted(out.items(), key=lambda kv: (size(kv[1]), kv[0])))


def _array(spots: list[dict], key: str, scale: float) -> np.ndarray:
    return scale * np.array([[[c[key] for c in row] for row in s["grid"]] for s in spots])


def _grouped(d: Decomposition) -> dict[str, float]:
    shares = d.shares
    return {g: sum(shares[k] for k in parts) for g, parts in GROUPS.items()}


def _band(spot: dict, key: str, scale: float) -> dict[str, float]:
    band = Band.of(scale * np.array([c[key] for row in spot["grid"] for c in row if c is not None]))
    nominal = scale * spot["nominal"][key]
    return {"nominal": nominal, "low": band.low, "high": band.high, "min": band.min, "max": band.max,
            "rel_width": float((band.high - band.low) / abs(nominal)) if nominal else math.inf,
            "contains_nominal": band.contains(nominal)}


def sensitivity(part, rows: list[dict], folder: pathlib.Path) -> PartReport:
    """The part's decomposition, fragile spots and figure (module docstring)."""
    if not rows:
        return PartReport({"runs_ok": 0}, [], ["No successful take-offs."])
    terrains = _spots(part, rows)
    complete = {t: [s for s in spots if s["complete"]] for t, spots in terrains.items()}
    numbers: dict[str, Any] = {"runs_ok": len(rows), "fragile_width": FRAGILE_WIDTH, "terrains": {},
                               "beta_rad_s2": float(rows[0]["config"]["brake.beta_rad_s2"])}
    lines = [f"Per spot: the configured take-off and {part.perturb.poses} poses x {part.perturb.models} models "
             f"(seed {part.perturb.seed}; the uncertainty model of `hop_sim.sim.uncertainty`). Shares of the sum of "
             "squares (`hop_sim.report.variance`); model: the model draws with their interactions with terrain and "
             "spot; only spots whose every perturbed run took off.", ""]
    table: dict[str, dict[str, dict[str, float]]] = {}
    for preset, spots in complete.items():
        entry = numbers["terrains"][preset] = {"spots": len(terrains[preset]), "complete": len(spots)}
        if len(spots) < 2:
            continue
        for name, (key, _label, scale) in QUANTITIES.items():
            d = decompose(_array(spots, key, scale)[None])
            table.setdefault(name, {})[terrain_label(preset)] = _grouped(d)
            entry[name] = {"shares": d.shares, "components": d.components(), "total_ss": d.total}
    k = min((len(s) for s in complete.values()), default=0)
    pooled = {}
    if len(complete) >= 2 and k >= 2:
        for name, (key, _label, scale) in QUANTITIES.items():
            d = decompose(np.stack([_array(spots[:k], key, scale) for spots in complete.values()]))
            pooled[name] = d
            table.setdefault(name, {})[f"all ({k} spots each)"] = _grouped(d)
            numbers[f"pooled_{name}"] = {"spots_per_terrain": k, "shares": d.shares, "components": d.components()}
    for name, rows_of in table.items():
        lines += [f"Shares of the spread of {QUANTITIES[name][1]}:", "",
                  "| terrain | " + " | ".join(GROUPS) + " |", "|---|" + "---|" * len(GROUPS)]
        lines += [f"| {label} | " + " | ".join(f"{100 * g[k_]:.1f} %" for k_ in GROUPS) + " |"
                  for label, g in rows_of.items()]
        lines.append("")
    for name, d in pooled.items():
        unit = QUANTITIES[name][1].split(" ", 1)[1].strip("()")
        lines += [f"Standard deviations of {name} by part, all terrains (variance components by the method of "
                  f"moments, `report.variance`; {unit}): " + ", ".join(
                      f"{part.replace('_x_', ' x ')} {math.sqrt(value):.3g}" for part, value in d.components().items())
                  + f"; the model's from {d.dof['model']} degrees of freedom.", ""]
    counts = [(len(complete[t]), len(spots)) for t, spots in terrains.items()]
    lines += [f"Spots whose every run took off (the decomposition's): {sum(c for c, _ in counts)} of "
              f"{sum(n for _, n in counts)}.", ""]
    lines += _position_lines(pooled)
    fragile_lines, fragile = _fragile(terrains, part.perturb.poses * part.perturb.models)
    numbers["fragile"] = fragile
    lines += fragile_lines
    figures = _figure(part, rows, table, complete, folder)
    if figures:
        lines = [f"![sensitivity]({rel(figures[0])})", ""] + lines
    return PartReport(numbers, figures, lines)


def _position_lines(pooled: dict[str, Decomposition]) -> list[str]:
    if "v_h" not in pooled:
        return ["Position against size: needs two terrains with two complete spots each.", ""]
    g = _grouped(pooled["v_h"])
    holds = g["spot"] > g["terrain"]
    return [f"Position against size with the model's uncertainty in (v_h, all terrains): spot {100 * g['spot']:.1f} %, "
            f"terrain {100 * g['terrain']:.1f} %, model {100 * g['model']:.1f} %, pose {100 * g['pose']:.1f} %, "
            f"model x pose {100 * g['model x pose']:.1f} %. \"The position explains more than the rock size\" "
            f"{'**holds**' if holds else '**does not hold**'} (spot share above terrain share).", ""]


def _fragile(terrains: dict[str, list[dict]], cells: int) -> tuple[list[str], dict[str, Any]]:
    """Spots whose v_h band is wider than FRAGILE_WIDTH, or where a perturbed run gave no
    take-off (those count as fragile: the perturbation changed the outcome), and how they are
    held; a spot whose configured run gave none has no band and is listed apart."""
    spots, unplaced = [], []
    for preset, mine in terrains.items():
        for s in mine:
            n = s["nominal"]
            failed = cells - sum(c is not None for row in s["grid"] for c in row)
            if n is None or failed > cells - 2:
                unplaced.append(f"{terrain_label(preset)} spot {s['spot']}")
                continue
            band = _band(s, "v_h_m_s", 1.0)
            spots.append({"terrain": preset, "spot": s["spot"], "x_m": n["x_m"], "y_m": n["y_m"], **band,
                          "failed": failed, "fragile": failed > 0 or band["rel_width"] > FRAGILE_WIDTH,
                          "kind": n.get("support_kind"), "rocks": n.get("support_rocks"),
                          "tilt_deg": n.get("support_tilt_deg")})
    if not spots:
        return [], {"spots": [], "without_band": unplaced}
    failing = [s for s in spots if s["failed"]]
    lines = [f"Fragile spots (v_h band 5-95 % wider than {100 * FRAGILE_WIDTH:g} % of the configured v_h, or a "
             f"perturbed run without take-off): {sum(s['fragile'] for s in spots)} of {len(spots)}; the configured "
             f"v_h lies inside its own band at {sum(s['contains_nominal'] for s in spots)} of {len(spots)} spots."]
    if failing:
        lines.append(f"At {len(failing)} spot(s) perturbed runs gave no take-off (" + ", ".join(
            f"{terrain_label(s['terrain'])} spot {s['spot']}: {s['failed']} of {cells}" for s in failing)
            + "); their errors are in `results.csv`, and they are left out of the decomposition.")
    if unplaced:
        lines.append(f"No band at {len(unplaced)} spot(s), whose configured run or all but one perturbed run gave no "
                     f"take-off: {', '.join(unplaced)}.")
    lines += ["",
             "| held by | spots | fragile | median band width |", "|---|---|---|---|"]
    tilts = [s["tilt_deg"] for s in spots if s["tilt_deg"] is not None]
    cut = float(np.median(tilts)) if tilts else None
    groups: dict[str, list[dict]] = {}
    for s in spots:
        groups.setdefault(f"terrain {terrain_label(s['terrain'])}", []).append(s)
    for s in sorted(spots, key=lambda s: str(s["kind"])):
        groups.setdefault(f"support {s['kind']}", []).append(s)
    for s in sorted(spots, key=lambda s: s["rocks"] or 0):
        groups.setdefault(f"{s['rocks']} rock{'s' if s['rocks'] != 1 else ''} touched", []).append(s)
    for s in sorted(spots, key=lambda s: s["tilt_deg"] if s["tilt_deg"] is not None else math.inf):
        if cut is not None and s["tilt_deg"] is not None:
            groups.setdefault(f"tilt {'<=' if s['tilt_deg'] <= cut else '>'} {cut:.1f} deg (median)", []).append(s)
    for label, mine in groups.items():
        widths = [s["rel_width"] for s in mine]
        lines.append(f"| {label} | {len(mine)} | {sum(s['fragile'] for s in mine)} | {100 * float(np.median(widths)):.1f} % |")
    lines.append("")
    worst = sorted(spots, key=lambda s: -s["rel_width"])[:5]
    lines += ["Widest bands:", "", "| terrain | spot (x, y) m | v_h configured | band 5-95 % | width | held by |",
              "|---|---|---|---|---|---|"]
    lines += [f"| {terrain_label(s['terrain'])} | ({s['x_m']:+.3f}, {s['y_m']:+.3f}) | {s['nominal']:.4f} | "
              f"{s['low']:.4f} .. {s['high']:.4f} | {100 * s['rel_width']:.0f} % | {s['kind']}, {s['rocks']} rocks, "
              f"tilt {s['tilt_deg']:.1f} deg |" for s in worst]
    lines.append("")
    return lines, {"spots": spots, "count": sum(s["fragile"] for s in spots), "without_band": unplaced}


def _figure(part, rows, table, complete, folder: pathlib.Path) -> list[str]:
    """Stacked shares of v_h and theta_h per terrain, and each spot's band width against its tilt."""
    if not table:
        return []
    fig, ax = figure(1, 3, size=(13.0, 4.6))
    for a, name in zip(ax[0, :2], ("v_h", "theta_h")):
        labels = list(table.get(name, {}))
        left = np.zeros(len(labels))
        for i, group in enumerate(GROUPS):
            share = np.array([100 * table[name][lbl][group] for lbl in labels])
            a.barh(labels, share, left=left, color=f"C{i}", label=group)
            left += share
        a.set(xlabel="share of the sum of squares (%)", ylabel=terrain_axis(labels), xlim=(0, 100),
              title=f"What the spread of {QUANTITIES[name][1]} goes with")
        a.invert_yaxis()
    ax[0, 0].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=len(GROUPS))
    b = ax[0, 2]
    for i, (preset, spots) in enumerate(complete.items()):
        pts = [(s["nominal"].get("support_tilt_deg"), _band(s, "v_h_m_s", 1.0)["rel_width"]) for s in spots]
        pts = [(t, w) for t, w in pts if t is not None]
        if pts:
            b.scatter(*zip(*[(t, 100 * w) for t, w in pts]), s=14, color=f"C{i}", label=terrain_label(preset))
    b.axhline(100 * FRAGILE_WIDTH, color="k", lw=1, ls="--", label=f"fragile: {100 * FRAGILE_WIDTH:g} %")
    b.set(xlabel="tilt of the resting rover (deg)", ylabel="v_h band 5-95 % / configured v_h (%)",
          title="Band width of each spot", ylim=(0, None))
    b.legend(fontsize=7)
    caption(fig, part, rows)
    return save(fig, folder, f"{part.name}_shares")


def summary(study, reports: dict[str, PartReport]) -> list[str]:
    """Each pair of the study's sensitivity parts at the same spots and different beta: does the
    lower beta's band of k = v_h / beta hold the higher beta's configured k, spot by spot?"""
    parts = [p for p in study.parts if p.analysis == "sensitivity" and reports[p.name].numbers.get("fragile")]
    lines: list[str] = []
    for i, low in enumerate(parts):
        for high in parts[i + 1:]:
            a, b = reports[low.name].numbers, reports[high.name].numbers
            if a["beta_rad_s2"] > b["beta_rad_s2"]:
                (low, a), (high, b) = (high, b), (low, a)
            if a["beta_rad_s2"] == b["beta_rad_s2"]:
                continue
            lines += _k_lines(low.name, a, high.name, b)
    return lines


def _k_lines(low: str, a: dict, high: str, b: dict) -> list[str]:
    """The k comparison of part ``low`` (lower beta) against part ``high``."""
    def place(spot):
        return spot["terrain"], round(spot["x_m"], 9), round(spot["y_m"], 9)

    trial = {place(s): s for s in a["fragile"]["spots"]}
    pairs = [(trial[place(s)], s) for s in b["fragile"]["spots"] if place(s) in trial]
    if not pairs:
        return []
    beta_a, beta_b = a["beta_rad_s2"], b["beta_rad_s2"]
    by_terrain: dict[str, list[tuple[bool, float]]] = {}
    for t, r in pairs:
        k_real = r["nominal"] / beta_b
        inside = t["low"] / beta_a <= k_real <= t["high"] / beta_a
        by_terrain.setdefault(t["terrain"], []).append((inside, k_real / (t["nominal"] / beta_a)))
    lines = [f"## The trial hop's k at the same spot ({low} at beta = {beta_a:g}, {high} at beta = {beta_b:g} rad/s^2)",
             "", f"k = v_h / beta of the configured take-off at beta = {beta_b:g} against the 5-95 % band of k over the "
             f"perturbed take-offs at beta = {beta_a:g}, at the same spots:", "",
             "| terrain | spots | inside the band | median k ratio (real / trial) | range |", "|---|---|---|---|---|"]
    everything = [x for v in by_terrain.values() for x in v]
    for label, mine in [*((terrain_label(t), v) for t, v in by_terrain.items()), ("all", everything)]:
        ratios = [x[1] for x in mine]
        lines.append(f"| {label} | {len(mine)} | {sum(x[0] for x in mine)} | {float(np.median(ratios)):.3f} | "
                     f"{min(ratios):.3f} .. {max(ratios):.3f} |")
    return lines + [""]
