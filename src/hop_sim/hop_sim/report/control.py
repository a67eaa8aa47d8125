"""Control study analysis: how close the real hop lands to its target, per method and terrain
(issue 7; ``analysis: control`` parts of a study, rows of the study store's ``control_runs``).

Errors are relative to the target: ``e = (distance - target) / target``, signed (negative:
short), for the first touchdown and, when the part follows the hops to rest, the rest position;
distances are horizontal from the real hop's take-off point. Per method and terrain:

- the median of ``|e|``, its interquartile range (Q3 - Q1 of ``|e|``, numpy's linear
  quartiles) and its 95th percentile: what a user can expect, and how bad it gets;
- the median of ``e``: the bias, which a later hop could correct.

Figures (PNG + SVG, ``figures/``): box plots of ``e`` per terrain and method (matplotlib's
whiskers at 1.5 IQR), ``e`` against the target distance per method, and the take-off model
behind the errors (real ``k = v_h / beta`` over the calibrated ``k``, real theta_h minus the
calibrated one, against beta over the calibration's beta).
"""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np

from hop_sim.report.figures import box_legend_handles, caption, figure, plain_log_ticks, rel, save, terrain_axis
from hop_sim.report.part import PartReport, terrain_label

METHOD_LABELS = {
    "flat": "flat: k, theta_h from flat ground (no trial hop)",
    "paper": "paper: trial hop, eqs. 30-31",
    "repeated": "repeated: k, theta_h from the real hop's own take-off, second hop",
    "shooting": "shooting: trial hop, integrated ballistic flight",
    "model": "model: trial hop, beta from the model's predicted hops",
    "model_rest": "model_rest: trial hop, beta whose ensemble of perturbed models rests at the target on median",
}
METHOD_ORDER = ("flat", "paper", "repeated", "shooting", "model", "model_rest")
TRAVERSE_LABELS = {
    "paper": "paper: eqs. 30-31, re-calibrated on every hop (the paper's strategy repeated)",
    "shooting": "shooting: the integrated ballistic flight, re-calibrated on every hop",
    "model": "model: each hop's first touchdown aimed at the goal by the model",
    "model_rest": "model_rest: each hop's predicted median rest aimed at the goal",
}
#: What a control figure's caption states from the rows' configurations (beta is the plan's).
CAPTION_KEYS = ("contact.friction_mu", "brake.t_c_s")
#: The quantity of an error column, as a figure names it.
ERROR_NAMES = {"touchdown_rel_error": "First touchdown", "rest_rel_error": "Rest position"}


def error_stats(errors) -> dict[str, float]:
    """n, median / Q1 / Q3 / IQR / 95th percentile of |e|, and the median of e (bias)."""
    e = np.asarray([x for x in errors if x is not None and math.isfinite(x)], dtype=float)
    if len(e) == 0:
        return {"n": 0, "median_abs": math.nan, "q1_abs": math.nan, "q3_abs": math.nan, "iqr_abs": math.nan,
                "p95_abs": math.nan, "max_abs": math.nan, "median": math.nan}
    a = np.abs(e)
    q1, med, q3, p95 = np.percentile(a, [25.0, 50.0, 75.0, 95.0])
    return {"n": int(len(e)), "median_abs": float(med), "q1_abs": float(q1), "q3_abs": float(q3),
            "iqr_abs": float(q3 - q1), "p95_abs": float(p95), "max_abs": float(a.max()), "median": float(np.median(e))}


def group_label(row: dict[str, Any]) -> str:
    """The terrain, and the gravity where it is not the paper's uniform field."""
    cfg = row["config"]
    label = terrain_label(row["terrain"])
    if cfg.get("gravity.model") == "point_mass":
        body = cfg.get("gravity.body", "none")
        label += f", {body if body != 'none' else 'point mass'} lat {cfg.get('gravity.latitude_deg', 90.0):g}"
    return label


def _methods(rows) -> list[str]:
    present = {r["method"] for r in rows}
    return [m for m in METHOD_ORDER if m in present]


def _groups(rows) -> list[str]:
    return sorted({group_label(r) for r in rows}, key=lambda g: (g != "flat", _size(g), g))


def _size(label: str) -> float:
    try:
        return float(label.split("-")[0])
    except ValueError:
        return 0.0


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:.1f}"


def _cells(rows, methods, groups):
    """(terrain group, method, its rows) for every group, then "all", and method with rows."""
    for g in groups + ["all"]:
        for m in methods:
            sel = [r for r in rows if r["method"] == m and (g == "all" or group_label(r) == g)]
            if sel:
                yield g, m, sel


def _stats_table(rows, key: str, methods, groups) -> tuple[list[str], dict]:
    lines = ["| terrain | method | runs ok | median abs error (%) | IQR of abs error (%) | 95th pct abs error (%) "
             "| max abs (%) | median signed error (%) |", "|---|---|---|---|---|---|---|---|"]
    numbers: dict[str, dict] = {}
    for g, m, sel in _cells(rows, methods, groups):
            s = error_stats(r[key] for r in sel if r["ok"])
            numbers.setdefault(g, {})[m] = {**s, "runs": len(sel)}
            lines.append(f"| {g} | {m} | {s['n']}/{len(sel)} | {_pct(s['median_abs'])} | {_pct(s['iqr_abs'])} "
                         f"({_pct(s['q1_abs'])}-{_pct(s['q3_abs'])}) | {_pct(s['p95_abs'])} | {_pct(s['max_abs'])} | "
                         f"{100 * s['median']:+.1f} |" if s["n"] else f"| {g} | {m} | 0/{len(sel)} | n/a | n/a | n/a | n/a | n/a |")
    return lines, numbers


def _settings(part) -> tuple[str, ...]:
    """A control part's targets, methods, trial hop, headings and follow, as caption clauses."""
    c = part.control
    headings = ("one random heading per start" if c.headings_rad is None
                else f"headings {', '.join(f'{h:g}' for h in c.headings_rad)} rad")
    return (f"targets {', '.join(f'{t:g}' for t in c.targets_m)} m", f"methods {', '.join(c.methods)}",
            f"trial hop at beta_trial = {c.beta_trial_rad_s2:g} rad/s^2", headings, f"real hops followed to {c.follow}")


def _box(part, rows, key: str, methods, groups, title: str, folder: pathlib.Path, stem: str) -> list[str]:
    fig, ax = figure(size=(max(6.4, 1.5 + 0.35 * len(groups) * len(methods)) + 2.4, 4.8))
    a = ax[0, 0]
    width = 0.8 / len(methods)
    for j, m in enumerate(methods):
        data, where = [], []
        for i, g in enumerate(groups):
            e = [100 * r[key] for r in rows if r["ok"] and r["method"] == m and group_label(r) == g and r[key] is not None]
            if e:
                data.append(e)
                where.append(i + (j - 0.5 * (len(methods) - 1)) * width)
        if data:
            box = a.boxplot(data, positions=where, widths=0.9 * width, whis=1.5, patch_artist=True, manage_ticks=False,
                            medianprops={"color": "k"})
            for patch in box["boxes"]:
                patch.set_facecolor(f"C{METHOD_ORDER.index(m)}")
                patch.set_alpha(0.6)
            a.plot([], [], "s", color=f"C{METHOD_ORDER.index(m)}", alpha=0.6, label=m)
    a.axhline(0.0, color="k", lw=0.8, ls=":", label="on target")
    a.set_xticks(range(len(groups)), groups, rotation=20, ha="right", fontsize=8)
    a.set(xlabel=terrain_axis(groups), ylabel="relative error (distance - target) / target (%)", title=title)
    handles, _ = a.get_legend_handles_labels()
    a.legend(handles=handles + box_legend_handles(1.5, median_color="k"), fontsize=7, title="method",
             title_fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    caption(fig, part, rows, keys=CAPTION_KEYS, extra=_settings(part))
    return save(fig, folder, stem)


def _vs_target(part, rows, key: str, methods, groups, folder: pathlib.Path, stem: str) -> list[str]:
    fig, ax = figure(1, len(methods), size=(3.6 * len(methods), 4.4))
    targets = sorted({r["target_m"] for r in rows})
    for j, m in enumerate(methods):
        a = ax[0, j]
        for i, g in enumerate(groups):
            sel = [r for r in rows if r["ok"] and r["method"] == m and group_label(r) == g and r[key] is not None]
            if sel:
                jitter = 1.0 + 0.03 * (i - 0.5 * (len(groups) - 1))
                a.plot([r["target_m"] * jitter for r in sel], [100 * r[key] for r in sel], "o", ms=3, alpha=0.6,
                       color=f"C{i % 10}", label=g)
        med = [(t, 100 * float(np.median([r[key] for r in rows if r["ok"] and r["method"] == m
                                          and r["target_m"] == t and r[key] is not None])))
               for t in targets if any(r["ok"] and r["method"] == m and r["target_m"] == t and r[key] is not None
                                       for r in rows)]
        if med:
            a.plot(*zip(*med), "k-", lw=1.5, label="median, all terrains")
        a.axhline(0.0, color="grey", lw=0.8, label="on target")
        a.set_xscale("log")
        a.set_xticks(targets, [f"{t:g}" for t in targets])
        a.set_xticks([], minor=True)
        a.set(xlabel="target distance (m)", title=f"method {m}",
              ylabel="relative error (distance - target) / target (%)" if j == 0 else "relative error (%)")
    entries = {label: h for a in ax[0] for h, label in zip(*a.get_legend_handles_labels())}
    ax[0, -1].legend(entries.values(), entries.keys(), fontsize=6, title="terrain", title_fontsize=6)
    spread = 3.0 * 0.5 * (len(groups) - 1)
    caption(fig, part, rows, title=f"{ERROR_NAMES.get(key, key)}: error against target distance",
            keys=CAPTION_KEYS, extra=_settings(part) + ((f"markers moved by up to {spread:g}% along the target "
                                                         "axis, one offset per terrain, to keep them apart",)
                                                        if len(groups) > 1 else ()))
    return save(fig, folder, stem)


def _takeoff_model(part, rows, folder: pathlib.Path, stem: str) -> list[str]:
    """Why the paper's method misses: the real hop's k and theta_h against the trial's."""
    sel = [r for r in rows if r["method"] == "paper" and r["ok"] and r["real_k_m_s"] and r["k_m_s"]]
    if not sel:
        return []
    groups = _groups(sel)
    fig, ax = figure(1, 2, size=(10.0, 4.0))
    for i, g in enumerate(groups):
        mine = [r for r in sel if group_label(r) == g]
        ratio = [r["beta_rad_s2"] * r["trial_k_m_s"] / r["trial_v_h_m_s"] for r in mine]
        ax[0, 0].plot(ratio, [r["real_k_m_s"] / r["k_m_s"] for r in mine], "o", ms=3, color=f"C{i % 10}", label=g)
        ax[0, 1].plot(ratio, [math.degrees(r["theta_h_rad"] - r["theta_cal_rad"]) for r in mine], "o", ms=3,
                      color=f"C{i % 10}", label=g)
    ax[0, 0].axhline(1.0, color="k", lw=0.8, label="real k = trial k")
    ax[0, 1].axhline(0.0, color="k", lw=0.8, label="real theta_h = trial theta_h")
    ax[0, 0].set(xscale="log", xlabel="beta / beta_trial", ylabel="real k / trial k (eq. 30's k)",
                 title="v_h = k beta? (paper's real hops)")
    ax[0, 1].set(xscale="log", xlabel="beta / beta_trial", ylabel="real theta_h - trial theta_h (deg)",
                 title="theta_h the trial's?")
    for a in ax[0]:
        plain_log_ticks(a)
        a.legend(fontsize=6, title="terrain", title_fontsize=6)
    caption(fig, part, sel, title="Paper's method: the real take-off against the trial hop's", keys=CAPTION_KEYS,
            extra=_settings(part))
    return save(fig, folder, stem)


def traverse(part, rows: list[dict]) -> PartReport:
    """A control part of traverses (``rows``: those that ran): how often each method brings the
    rover to rest within the tolerance of the goal, in how many hops, and how far it ends."""
    tolerance, budget = part.control.traverse
    methods, groups = _methods(rows), _groups(rows)
    lines = [f"Traverses to goals {', '.join(f'{t:g}' for t in part.control.targets_m)} m away, one random heading "
             f"per start; done when the rover rests within {tolerance:g} m of the goal, at most {budget} hops (trial "
             f"hops included); every hop followed to rest.", ""]
    lines += [f"- `{m}`: {TRAVERSE_LABELS[m]}" for m in methods] + [""]
    lines += ["| terrain | method | traverses | reached | hops, median (reached) | hops, median (all) "
              "| final distance median (m) | final distance 90th pct (m) | how the others ended |",
              "|---|---|---|---|---|---|---|---|---|"]
    numbers: dict[str, dict] = {}
    for g, m, sel in _cells(rows, methods, groups):
            reached = [r for r in sel if r["final_distance_m"] is not None and r["final_distance_m"] <= tolerance]
            final = np.array([r["final_distance_m"] for r in sel if r["final_distance_m"] is not None], dtype=float)
            ends: dict[str, int] = {}
            for r in sel:
                if r not in reached:
                    kind = "budget spent" if "budget" in (r["error"] or "") else (r["error"] or "?").split(":")[0]
                    ends[kind] = ends.get(kind, 0) + 1
            cell = {"traverses": len(sel), "reached": len(reached),
                    "hops_median_reached": float(np.median([r["hops"] for r in reached])) if reached else math.nan,
                    "hops_median": float(np.median([r["hops"] for r in sel])),
                    "final_median_m": float(np.median(final)) if len(final) else math.nan,
                    "final_p90_m": float(np.percentile(final, 90)) if len(final) else math.nan, "ends": ends}
            numbers.setdefault(g, {})[m] = cell
            lines.append(f"| {g} | {m} | {len(sel)} | {len(reached)} ({100 * len(reached) / len(sel):.0f}%) | "
                         f"{cell['hops_median_reached']:g} | {cell['hops_median']:g} | {cell['final_median_m']:.3f} | "
                         f"{cell['final_p90_m']:.3f} | " + (", ".join(f"{k} ({n})" for k, n in ends.items()) or "-") + " |")
    return PartReport({"runs_ok": len(rows), "traverse": numbers}, [], lines + [""])


def _band_coverage(rows) -> list[str]:
    """How often the real hop rests inside the rest ensemble's 5-95 % band (``model_rest``)."""
    banded = [r for r in rows if r["method"] == "model_rest" and r["predicted_rest_low_m"] is not None
              and r["rest_m"] is not None]
    if not banded:
        return []
    inside = sum(r["predicted_rest_low_m"] <= r["rest_m"] <= r["predicted_rest_high_m"] for r in banded)
    width = np.median([(r["predicted_rest_high_m"] - r["predicted_rest_low_m"]) / r["target_m"] for r in banded])
    return [f"- `model_rest`: the real hop rests inside the ensemble's 5-95 % band in {inside} of {len(banded)} hops; "
            f"the band's width is {100 * width:.0f}% of the target (median).", ""]


def control(part, rows: list[dict], folder: pathlib.Path) -> PartReport:
    """The analysis of one ``analysis: control`` part (``rows``: its ok rows)."""
    if part.control.traverse is not None:
        return traverse(part, rows)
    if not rows:
        return PartReport({"runs_ok": 0}, [], ["No real hop touched down."])
    methods, groups = _methods(rows), _groups(rows)
    c = part.control
    figures: list[str] = []
    lines = [f"Targets {', '.join(f'{t:g}' for t in c.targets_m)} m; methods: {', '.join(methods)}; trial hop at "
             f"beta_trial = {c.beta_trial_rad_s2:g} rad/s^2; every hop from the same settled start; real hops followed "
             f"to {c.follow}. Errors: (distance - target) / target, distance horizontal from the real hop's take-off.",
             ""]
    lines += [f"- `{m}`: {METHOD_LABELS[m]}" for m in methods] + [""]
    figures += _box(part, rows, "touchdown_rel_error", methods, groups, "First touchdown: error per terrain and method",
                    folder, f"{part.name}_touchdown_error_box")
    figures += _vs_target(part, rows, "touchdown_rel_error", methods, groups, folder, f"{part.name}_touchdown_error_vs_target")
    lines += [f"![first-touchdown error per terrain and method]({rel(figures[0])})", "",
              f"![first-touchdown error against target distance]({rel(figures[2])})", "",
              "First touchdown, absolute relative error:", ""]
    table, touchdown = _stats_table(rows, "touchdown_rel_error", methods, groups)
    lines += table + [""]
    numbers: dict[str, Any] = {"runs_ok": len(rows), "touchdown": touchdown}
    if c.follow == "rest":
        figures += _box(part, rows, "rest_rel_error", methods, groups, "Rest position: error per terrain and method",
                        folder, f"{part.name}_rest_error_box")
        lines += [f"![rest error per terrain and method]({rel(figures[-2])})", "", "Rest position (after the bounces), "
                  "absolute relative error:", ""]
        table, rest = _stats_table(rows, "rest_rel_error", methods, groups)
        lines += table + [""] + _band_coverage(rows)
        numbers["rest"] = rest
    model = _takeoff_model(part, rows, folder, f"{part.name}_takeoff_model")
    if model:
        figures += model
        lines += [f"![real take-off against the trial's]({rel(model[0])})", ""]
    per_target = {}
    lines += ["Median signed first-touchdown error (%) by target, all terrains of this part:", "",
              "| method | " + " | ".join(f"{t:g} m" for t in c.targets_m) + " |", "|---|" + "---|" * len(c.targets_m)]
    for m in methods:
        cells = []
        for t in c.targets_m:
            s = error_stats(r["touchdown_rel_error"] for r in rows if r["method"] == m and r["target_m"] == t)
            per_target.setdefault(m, {})[t] = s
            cells.append("n/a" if not s["n"] else f"{100 * s['median']:+.1f}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines.append("")
    numbers["per_target"] = per_target
    trial = [r for r in rows if r["method"] == "paper" and r["trial_theta_h_rad"] is not None]
    if trial:
        dtheta = np.degrees([r["theta_h_rad"] - r["trial_theta_h_rad"] for r in trial])
        dk = np.array([r["real_k_m_s"] / r["trial_k_m_s"] - 1.0 for r in trial])
        numbers["paper_takeoff"] = {"theta_minus_trial_deg_median": float(np.median(dtheta)),
                                    "k_over_trial_minus_1_median": float(np.median(dk))}
        lines.append(f"- Paper's real hop against its trial (median, 95th pct of |.|): theta_h differs by "
                     f"{np.median(dtheta):+.2f} deg ({np.percentile(np.abs(dtheta), 95):.2f} deg), k = v_h / beta by "
                     f"{100 * np.median(dk):+.1f}% ({100 * np.percentile(np.abs(dk), 95):.1f}%).")
    lines += _statement(touchdown, methods, groups)
    return PartReport(numbers, figures, lines)


def _statement(touchdown: dict, methods, groups) -> list[str]:
    """The accuracy a user can expect, in words, from the table's numbers."""
    lines = []
    for g in groups:
        cells = touchdown.get(g, {})
        parts = [f"`{m}` median {_pct(cells[m]['median_abs'])}%, 95% within {_pct(cells[m]['p95_abs'])}% "
                 f"(bias {100 * cells[m]['median']:+.1f}%)" for m in methods if m in cells and cells[m]["n"]]
        if parts:
            lines.append(f"- {g}: " + "; ".join(parts) + ".")
    paper, flat, repeated = (touchdown.get("all", {}).get(m) for m in ("paper", "flat", "repeated"))
    if paper and paper["n"]:
        lines.append(f"- **Expect** (all terrains of this part): the paper's strategy puts the first touchdown within "
                     f"{_pct(paper['median_abs'])}% of the target half the time and within {_pct(paper['p95_abs'])}% "
                     f"in 95% of hops (median signed error {100 * paper['median']:+.1f}%).")
    if paper and flat and paper["n"] and flat["n"]:
        better = paper["median_abs"] < flat["median_abs"]
        lines.append(f"- The trial hop {'improves on' if better else 'does not improve on'} the flat-ground calibration "
                     f"here: median |e| {_pct(paper['median_abs'])}% against {_pct(flat['median_abs'])}%, 95th "
                     f"percentile {_pct(paper['p95_abs'])}% against {_pct(flat['p95_abs'])}%.")
    if paper and repeated and paper["n"] and repeated["n"]:
        better = repeated["median_abs"] < paper["median_abs"]
        lines.append(f"- A second hop calibrated on the first {'improves' if better else 'does not improve'} on it: "
                     f"median |e| {_pct(repeated['median_abs'])}% against {_pct(paper['median_abs'])}%, 95th "
                     f"percentile {_pct(repeated['p95_abs'])}% against {_pct(paper['p95_abs'])}%.")
    return lines


def summary(study, reports: dict[str, PartReport]) -> list[str]:
    """The study's control parts side by side: the accuracy to expect, per part and method."""
    parts = [p for p in study.parts if p.analysis == "control" and "touchdown" in reports[p.name].numbers]
    if not parts:
        return []
    lines = ["## Accuracy to expect (control parts)", "",
             "First-touchdown error over all runs of each part: median |e| / 95th percentile |e| / median e (%).", "",
             "| part | " + " | ".join(METHOD_ORDER) + " |", "|---|" + "---|" * len(METHOD_ORDER)]
    for p in parts:
        cells = reports[p.name].numbers["touchdown"].get("all", {})
        lines.append(f"| {p.name} | " + " | ".join(
            f"{_pct(cells[m]['median_abs'])} / {_pct(cells[m]['p95_abs'])} / {100 * cells[m]['median']:+.1f}"
            if m in cells and cells[m]["n"] else "-" for m in METHOD_ORDER) + " |")
    return lines + [""]
