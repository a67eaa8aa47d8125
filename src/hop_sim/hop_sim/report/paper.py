"""The paper's analyses of a study's parts: the friction sweep (Figs. 4-6, §3.1.4), the take-offs
from random positions (Table 2, the ANOVA of eqs. 22-29, Figs. 7-8, §2.2) and the one-key
sweeps of §3.1 (brake duration, beta with eq. 30's fit, Young's modulus, friction).

Which of the paper's conclusions hold is decided by rules stated in the report (``RULES``) from
the data; nothing in the report is written in advance but the paper's own numbers.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from hop_sim.config import unit_of
from hop_sim.report.figures import box_legend_handles, caption, figure, plain_log_ticks, rel, save, terrain_axis
from hop_sim.report.part import PartReport, rock_size_cm, terrain_label
from hop_sim.report.stats import (
    TUKEY_K,
    Anova,
    GroupStats,
    anova_from_summary,
    arccot_deg,
    group_stats,
    one_way_anova,
    proportional_fit,
    spearman,
    strictly_monotonic,
)

#: A take-off angle "follows arccot(mu)" within this (deg).
ANGLE_TOL_DEG = 2.0
#: Eq. 30's proportionality "holds" at or above this R^2.
LINEAR_R2 = 0.99
#: Saturation (§3.1.1): v_h within this fraction of its value at the longest brake.
SATURATION_REL = 0.01
SIGNIFICANCE = 0.001

RULES = (
    f"range without outliers: max - min of the values inside Tukey's fences [Q1 - {TUKEY_K:g} IQR, "
    f"Q3 + {TUKEY_K:g} IQR] (the box plots' whiskers)",
    f"angle law: |theta_h - arccot(mu)| <= {ANGLE_TOL_DEG:g} deg",
    f"significant: p < {SIGNIFICANCE:g}",
    f"v_h proportional to beta (eq. 30): R^2 >= {LINEAR_R2:g} for the fit through the origin",
    f"brake saturation: from some t_c on, take-off before the brake ends and v_h within "
    f"{100 * SATURATION_REL:g}% of its value at the longest t_c",
    "monotonic in rock size: strictly increasing or decreasing over the rock terrains in size order",
)

#: The paper's Table 2 (v_h, m/s; 100 positions per terrain at mu = 0.75) and its ANOVA (§2.2).
PAPER_TABLE2 = {
    "rocks_1_2cm": (0.0140, 0.0102, 0.0340),
    "rocks_3_4cm": (0.0157, 0.0073, 0.0285),
    "rocks_5_6cm": (0.0104, 0.0081, 0.0322),
    "rocks_7_8cm": (0.0083, 0.0076, 0.0318),
    "rocks_9_10cm": (0.0207, 0.0103, 0.0301),
    "rocks_11_12cm": (0.0189, 0.0074, 0.0337),
}
PAPER_N = 100
PAPER_ANOVA = {"ss_b": 0.0115, "ss_w": 0.0437, "ms_b": 2.29e-3, "ms_w": 7.36e-5, "f": 31.10,
               "df_b": 5, "df_w": 594, "p": 3.51e-28, "eta2": 0.208}
PAPER_MU_MC = 0.75


@dataclass
class Series:
    """The ok runs of one terrain, seed and position, ordered by the swept value."""

    label: str
    terrain: str
    size_cm: float | None
    x: np.ndarray
    v_h: np.ndarray
    theta_deg: np.ndarray
    time_s: np.ndarray
    micro: np.ndarray
    place: tuple = ()   # (terrain, terrain seed, x, y): what the series' runs share


def _series(rows: list[dict], key: str) -> list[Series]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["terrain"], r["terrain_seed"], round(r["x_m"], 9), round(r["y_m"], 9)), []).append(r)
    seeds = {k[:2] for k in groups}
    places = {k[2:] for k in groups}
    out = []
    for (preset, seed, x, y), members in groups.items():
        members.sort(key=lambda r: r["config"][key])
        label = terrain_label(preset)
        if len({s for p, s in seeds if p == preset}) > 1:
            label += f" seed {seed}"
        if len(places) > 1:
            label += f" at ({x:.2f}, {y:.2f})"
        out.append(Series(label=label, terrain=preset, size_cm=rock_size_cm(members[0]["config"]),
                          x=np.array([r["config"][key] for r in members], dtype=float),
                          v_h=np.array([r["v_h_m_s"] for r in members]),
                          theta_deg=np.degrees([r["theta_h_rad"] for r in members]),
                          time_s=np.array([r["takeoff_time_s"] for r in members]),
                          micro=np.array([r["micro_contacts"] for r in members]), place=(preset, seed, x, y)))
    return sorted(out, key=lambda s: (s.size_cm or 0.0, s.label))



def _fmt(value: float | None, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value:.{digits}g}" if abs(value) < 1e-3 and value != 0 else f"{value:.{digits}f}"


def _trend(rho: float) -> str:
    if not math.isfinite(rho):
        return "no rank trend"
    return "rises" if rho > 0 else "falls" if rho < 0 else "no rank trend"


def _verdict(ok: bool | None) -> str:
    return {True: "**holds**", False: "**does not hold**", None: "**not testable here**"}[ok]



def _angle_claim(series: list[Series]) -> tuple[dict, list[str]]:
    """Paper Fig. 4 / §3.1.4: theta_h = arccot(mu) for every mu on every terrain."""
    numbers, lines = {}, []
    holds_all = True
    for s in series:
        dev = s.theta_deg - arccot_deg(s.x)
        bad = np.abs(dev) > ANGLE_TOL_DEG
        numbers[s.label] = {"max_abs_deviation_deg": float(np.abs(dev).max()),
                            "mu_outside_tolerance": s.x[bad].tolist()}
        holds_all &= not bad.any()
        if bad.any():
            above = bool(np.all(dev[bad] > 0))
            lines.append(f"  - {s.label}: off by up to {np.abs(dev).max():.2f} deg at mu = "
                         f"{', '.join(f'{m:g}' for m in s.x[bad])}" + (
                             "; theta_h stays above arccot(mu) there, the signature of a contact that sticks "
                             "rather than slides (eq. 21 assumes sliding; docs/physics.md)" if above else ""))
    return {"per_series": numbers, "holds": bool(holds_all)}, lines


def friction(part, rows: list[dict], folder: pathlib.Path) -> PartReport:
    """``analysis: friction``: theta_h and v_h against mu on each terrain (paper Figs. 4-6),
    from the configured model's runs; a part with model draws (``perturb``) judges the claims
    again under every model (``_under_models``)."""
    models: dict[int, list[dict]] = {}
    for r in rows:
        models.setdefault(r.get("model") or 0, []).append(r)
    rows = models.pop(0, [])
    series = _series(rows, "contact.friction_mu")
    if not series:
        return PartReport({"runs_ok": 0}, [], ["No successful take-offs."])
    mu_all = np.unique(np.concatenate([s.x for s in series]))
    rocks = [s for s in series if s.size_cm is not None]
    figures = _friction_figures(part, rows, series, rocks, mu_all, folder)
    lines = [f"![theta_h against mu]({rel(figures[0])})", "",
             f"![v_h against mu]({rel(figures[2])})", ""]
    if len(figures) > 4:
        lines += [f"![v_h against rock size]({rel(figures[4])})", ""]
    lines += ["| terrain | mu | theta_h (deg) | arccot mu (deg) | v_h (m/s) | take-off (s) | micro-contacts |",
              "|---|---|---|---|---|---|---|"]
    for s in series:
        for i in range(len(s.x)):
            lines.append(f"| {s.label} | {s.x[i]:g} | {s.theta_deg[i]:.2f} | {arccot_deg(s.x[i]):.2f} | "
                         f"{s.v_h[i]:.5f} | {s.time_s[i]:.4f} | {s.micro[i]} |")
    lines.append("")
    numbers, claim_lines = _friction_claims(series, rocks, mu_all)
    lines += claim_lines
    numbers["runs_ok"] = len(rows)
    if models:
        numbers["models"], model_lines, model_figures = _under_models(part, rows, models, folder)
        lines += model_lines
        figures += model_figures
    return PartReport(numbers, figures, lines)


#: The parameters a model draw changes (``sim.uncertainty.model_overrides``), as the report names them.
_MODEL_KEYS = (("contact.youngs_modulus_pa", "E"), ("contact.damping_n_s_m3", "damping"),
               ("contact.v_eps_m_s", "v_eps"))


def _under_models(part, rows: list[dict], models: dict[int, list[dict]],
                  folder: pathlib.Path) -> tuple[dict[str, Any], list[str], list[str]]:
    """The friction claims judged under the configured model (``rows``) and each model draw:
    their numbers, report lines and a figure of v_h against mu with the models' range."""
    def place(r: dict) -> tuple:
        return r["terrain"], r["terrain_seed"], round(r["x_m"], 9), round(r["y_m"], 9), r["config"]["contact.friction_mu"]

    configured = {place(r): r for r in rows}
    judged, by_model = [], {}
    for m, mine in sorted({0: rows, **models}.items()):
        series = by_model[m] = _series(mine, "contact.friction_mu")
        rocks = [s for s in series if s.size_cm is not None]
        mu_all = np.unique(np.concatenate([s.x for s in series])) if series else np.array([])
        # A model's factors, from any of its runs against the configured run of the same place and mu.
        r, c = next(((r, configured[place(r)]) for r in mine if place(r) in configured), (None, None))
        factors = {name: (r["config"][key] / c["config"][key] if r else math.nan) for key, name in _MODEL_KEYS}
        angle, _ = _angle_claim(series)
        judged.append({"model": m, "runs_ok": len(mine), "factors": factors,
                       "rtol": mine[0]["config"]["integrator.rtol"] if mine else None,
                       "spread": _size_against_mu(rocks, mu_all), "angle_law": angle["holds"],
                       "angle_max_abs_deviation_deg": max((v["max_abs_deviation_deg"] for v in angle["per_series"].values()),
                                                          default=None),
                       "monotonic_in_size_at_mu": _monotonic_in_size(rocks, mu_all)})
    for j in judged:
        sp = j["spread"]
        j["ratio"] = sp["mean_range_across_terrains_m_s"] / sp["mean_range_across_mu_m_s"] if sp else None
    spreads = [j["spread"] for j in judged if j["spread"] is not None]
    wins = sum(sp["holds"] for sp in spreads)
    ratios = [j["ratio"] for j in judged if j["ratio"] is not None]
    lines = ["", f"### The sweep under {len(models)} model draws", "",
             "The same sweep under each model draw of the part's `perturb` block (Young's modulus, damping, "
             "v_eps and rtol from the uncertainty model of `hop takeoff --ensemble`, a Latin hypercube), "
             "the claims above judged again under each (model 0: the configured one):", "",
             "| model | E x | damping x | v_eps x | rtol | runs | v_h range over terrains (m/s) | over mu (m/s) | "
             "size moves v_h more than mu | angle law (max \\|dev\\|, deg) | monotonic in size at |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for j in judged:
        f, sp = j["factors"], j["spread"]
        lines.append(f"| {j['model']} | {f['E']:.3f} | {f['damping']:.3f} | {f['v_eps']:.3f} | {_fmt(j['rtol'], 2)} | "
                     f"{j['runs_ok']} | " + (f"{sp['mean_range_across_terrains_m_s']:.5f} | {sp['mean_range_across_mu_m_s']:.5f} | "
                                           f"{'yes' if sp['holds'] else 'no'}" if sp else "n/a | n/a | n/a") +
                     f" | {'yes' if j['angle_law'] else 'no'} ({_fmt(j['angle_max_abs_deviation_deg'], 2)}) | "
                     f"{len(j['monotonic_in_size_at_mu'])} mu |")
    lines += ["", f"- Rock size moves v_h more than mu does: holds under {wins} of {len(spreads)} models "
              + (f"(range over terrains / range over mu: {min(ratios):.2f} .. {max(ratios):.2f}"
                 + (f", configured {judged[0]['ratio']:.2f}" if judged[0]["ratio"] is not None else "") + ")."
                 if ratios else "."),
              f"- Angle law: holds under {sum(j['angle_law'] for j in judged)} of {len(judged)} models.",
              f"- No monotonic relation between v_h and rock size: holds under "
              f"{sum(not j['monotonic_in_size_at_mu'] for j in judged)} of {len(judged)} models."]
    numbers = {"per_model": judged, "size_wins": wins, "judged": len(spreads)}
    return numbers, lines, _models_figure(part, rows, by_model, sum(map(len, models.values())), folder)


def _models_figure(part, rows: list[dict], by_model: dict[int, list[Series]], drawn_runs: int,
                   folder: pathlib.Path) -> list[str]:
    """v_h against mu on each terrain: the configured model's line (``by_model[0]``, the series
    of ``rows``) and the range of the model draws' (``drawn_runs`` runs)."""
    drawn: dict[tuple, list[float]] = {}
    for m, series in by_model.items():
        for s in series if m else ():
            for mu, v_h in zip(s.x, s.v_h):
                drawn.setdefault((s.place, float(mu)), []).append(float(v_h))
    fig, ax = figure()
    for s in by_model[0]:
        spans = [drawn.get((s.place, float(mu)), []) for mu in s.x]
        line, = ax[0, 0].plot(s.x, s.v_h, "o-", ms=4, label=s.label)
        ax[0, 0].fill_between(s.x, [min(v, default=np.nan) for v in spans], [max(v, default=np.nan) for v in spans],
                              color=line.get_color(), alpha=0.2, lw=0)
    ax[0, 0].set(xlabel="friction coefficient mu", ylabel="take-off speed v_h (m/s)",
                 title=f"Take-off speed against friction, with the range of {len(by_model) - 1} model draws")
    ax[0, 0].legend(fontsize=7, title="terrain", title_fontsize=7)
    caption(fig, part, rows, extra=(f"lines: the configured model; bands: min to max of "
                                    f"{drawn_runs} more runs under the model draws",))
    return save(fig, folder, f"{part.name}_vh_vs_mu_models")


def _friction_figures(part, rows: list[dict], series: list[Series], rocks: list[Series], mu_all: np.ndarray,
                      folder: pathlib.Path) -> list[str]:
    """theta_h and v_h against mu (Figs. 4, 5) and, with two rock sizes or more, v_h against
    rock size at up to 7 values of mu (Fig. 6); each captioned with the part's parameters."""

    def against_mu(value: str, style: str, ylabel: str, title: str, name: str, reference=None) -> list[str]:
        fig, ax = figure()
        if reference is not None:
            reference(ax[0, 0])
        for s in series:
            ax[0, 0].plot(s.x, getattr(s, value), style, ms=4, label=s.label)
        ax[0, 0].set(xlabel="friction coefficient mu", ylabel=ylabel, title=title)
        ax[0, 0].legend(fontsize=7, title="terrain", title_fontsize=7)
        caption(fig, part, rows)
        return save(fig, folder, f"{part.name}_{name}")

    def angle_law(axis) -> None:
        grid = np.linspace(mu_all.min(), mu_all.max(), 200)
        axis.plot(grid, arccot_deg(grid), "b-", lw=2, label="arccot(mu)")

    figures = against_mu("theta_deg", "o--", "take-off angle theta_h (deg)",
                         "Take-off angle against friction (cf. paper Fig. 4)", "theta_vs_mu", angle_law)
    figures += against_mu("v_h", "o-", "take-off speed v_h (m/s)",
                          "Take-off speed against friction (cf. paper Fig. 5)", "vh_vs_mu")
    if len({s.size_cm for s in rocks}) >= 2:
        picks = mu_all[np.unique(np.linspace(0, len(mu_all) - 1, min(7, len(mu_all))).round().astype(int))]
        fig, ax = figure()
        for mu in picks:
            pts = sorted((s.size_cm, float(s.v_h[np.flatnonzero(np.isclose(s.x, mu))[0]]))
                         for s in rocks if np.isclose(s.x, mu).any())
            ax[0, 0].plot(*zip(*pts), "o-", ms=4, label=f"mu = {mu:g}")
        ax[0, 0].set(xlabel="rock size, bin middle (cm)", ylabel="take-off speed v_h (m/s)",
                     title="Take-off speed against rock size (cf. paper Fig. 6)")
        ax[0, 0].legend(fontsize=7, title="friction coefficient", title_fontsize=7)
        caption(fig, part, rows, extra=("rock terrains only",) if len(rocks) < len(series) else ())
        figures += save(fig, folder, f"{part.name}_vh_vs_rock_size")
    return figures


def _friction_claims(series: list[Series], rocks: list[Series],
                     mu_all: np.ndarray) -> tuple[dict[str, Any], list[str]]:
    """The paper's statements on friction (§2.2, §3.1.4, Figs. 4-6), judged: their numbers and
    lines."""
    angle, angle_lines = _angle_claim(series)
    numbers: dict[str, Any] = {"angle_law": angle}
    lines = [f"- Angle law (paper Fig. 4: all 13 values on all six terrains agree with arccot(mu)): "
             f"{_verdict(angle['holds'])} on our terrains."]
    lines += angle_lines
    spread = _size_against_mu(rocks, mu_all)
    if spread is not None:
        numbers["spread"] = spread
        lines.append(f"- Rock size moves v_h more than mu does (paper Figs. 5-6): {_verdict(spread['holds'])}: "
                     f"v_h ranges over the terrains by {spread['mean_range_across_terrains_m_s']:.5f} m/s on average "
                     f"(at fixed mu), over mu by {spread['mean_range_across_mu_m_s']:.5f} m/s (on a fixed terrain).")
    if len({s.size_cm for s in rocks}) >= 3:
        monotonic = _monotonic_in_size(rocks, mu_all)
        numbers["monotonic_in_size_at_mu"] = monotonic
        lines.append(f"- No monotonic relation between v_h and rock size (paper §2.2): "
                     f"{_verdict(not monotonic)}: v_h is monotonic in rock size at "
                     f"{len(monotonic)} of {len(mu_all)} friction values"
                     + (f" (mu = {', '.join(f'{m:g}' for m in monotonic)})." if monotonic else "."))
    trends = {s.label: {"rho_time_mu": spearman(s.x, s.time_s), "rho_vh_mu": spearman(s.x, s.v_h),
                        "vh_relative_range": float(np.ptp(s.v_h) / s.v_h.mean())} for s in series}
    numbers["trends"] = trends
    ranked = [t for t in trends.values() if math.isfinite(t["rho_time_mu"])]
    falls = [t for t in ranked if t["rho_time_mu"] < 0]
    lines.append(f"- Take-off time falls with mu (paper §3.1.4): {_verdict(len(falls) == len(ranked) if ranked else None)}"
                 f" on {len(falls)} of {len(ranked)} terrains with a rank trend (Spearman rho of time against mu: "
                 + ", ".join(f"{lbl} {_fmt(t['rho_time_mu'], 2)}" for lbl, t in trends.items()) + ").")
    lines.append("- v_h against mu (paper §3.1.4: a small change whose trend depends on the terrain): "
                 + ", ".join(f"{lbl}: {_trend(t['rho_vh_mu'])} "
                             f"({100 * t['vh_relative_range']:.1f}% range)" for lbl, t in trends.items()) + ".")
    return numbers, lines


def _size_against_mu(rocks: list[Series], mu_all: np.ndarray) -> dict[str, Any] | None:
    """Paper Figs. 5-6: v_h's range over the rock terrains at each mu they share (mean over mu)
    against its range over mu on each terrain (mean over terrains); None for fewer than two
    rock sizes."""
    if len({s.size_cm for s in rocks}) < 2:
        return None
    common = [mu for mu in mu_all if all(np.isclose(s.x, mu).any() for s in rocks)]
    across_terrains = float(np.mean([np.ptp([s.v_h[np.isclose(s.x, mu)][0] for s in rocks]) for mu in common]))
    across_mu = float(np.mean([np.ptp(s.v_h) for s in rocks]))
    return {"mean_range_across_terrains_m_s": across_terrains, "mean_range_across_mu_m_s": across_mu,
            "holds": across_terrains > across_mu}


def _monotonic_in_size(rocks: list[Series], mu_all: np.ndarray) -> list[float]:
    """The values of mu at which v_h is strictly monotonic in rock size over every rock terrain."""
    by_size = sorted(rocks, key=lambda s: s.size_cm)
    return [float(mu) for mu in mu_all
            if all(np.isclose(s.x, mu).any() for s in by_size)
            and strictly_monotonic([s.v_h[np.isclose(s.x, mu)][0] for s in by_size])]


def positions(part, rows: list[dict], folder: pathlib.Path) -> PartReport:
    """``analysis: positions``: v_h and theta_h over random positions per terrain, our Table 2
    and ANOVA (eqs. 22-29) beside the paper's (Figs. 7-8, §2.2)."""
    by_terrain: dict[str, list[dict]] = {}
    for r in rows:
        by_terrain.setdefault(r["terrain"], []).append(r)
    order = sorted(by_terrain, key=lambda p: (rock_size_cm(by_terrain[p][0]["config"]) or 0.0, p))
    if not order:
        return PartReport({"runs_ok": 0}, [], ["No successful take-offs."])
    mu = float(rows[0]["config"]["contact.friction_mu"])
    labels = [terrain_label(p) for p in order]
    v = [np.array([r["v_h_m_s"] for r in by_terrain[p]]) for p in order]
    th = [np.degrees([r["theta_h_rad"] for r in by_terrain[p]]) for p in order]
    table = [group_stats(lbl, vals) for lbl, vals in zip(labels, v)]
    angles = [group_stats(lbl, vals) for lbl, vals in zip(labels, th)]
    figures = _positions_figures(part, rows, v, th, labels, mu, folder)

    ours = one_way_anova(v) if len(v) >= 2 else None
    ours_summary = anova_from_summary([t.mean for t in table], [t.std for t in table], [t.n for t in table]) \
        if ours is not None and all(t.n > 1 for t in table) else None
    paper = anova_from_summary([PAPER_TABLE2[p][0] for p in PAPER_TABLE2], [PAPER_TABLE2[p][1] for p in PAPER_TABLE2],
                               [PAPER_N] * len(PAPER_TABLE2))
    lines = [f"![v_h box plots]({rel(figures[0])})", "", f"![theta_h box plots]({rel(figures[2])})", ""]
    lines += _table2_lines(order, table) + _anova_lines(ours, ours_summary, paper)

    target = arccot_deg(mu)
    lines += [f"Take-off angle against arccot({mu:g}) = {target:.2f} deg:", "",
              "| terrain | mean theta_h (deg) | std | within 2 deg |", "|---|---|---|---|"]
    within = []
    for a, vals in zip(angles, th):
        frac = float(np.mean(np.abs(vals - target) <= ANGLE_TOL_DEG))
        within.append(frac)
        lines.append(f"| {a.label} | {a.mean:.2f} | {_fmt(a.std, 2)} | {100 * frac:.0f}% |")
    lines.append("")

    numbers: dict[str, Any] = {
        "mu": mu, "table2": [asdict(t) for t in table], "theta_deg": [asdict(a) for a in angles],
        "anova": None if ours is None else asdict(ours),
        "anova_from_summary": None if ours_summary is None else asdict(ours_summary),
        "paper_anova_recomputed": asdict(paper), "paper_anova_printed": PAPER_ANOVA}
    sizes = [rock_size_cm(by_terrain[p][0]["config"]) for p in order]
    claims, claim_lines = _positions_claims(mu, order, sizes, table, angles, within, ours)
    lines += claim_lines
    numbers["claims"] = claims
    numbers["runs_ok"] = len(rows)
    return PartReport(numbers, figures, lines)


def _positions_figures(part, rows: list[dict], v: list[np.ndarray], th: list[np.ndarray], labels: list[str],
                       mu: float, folder: pathlib.Path) -> list[str]:
    """Box plots of v_h (Fig. 7) and theta_h (Fig. 8) per terrain, whiskers at Tukey's fences,
    each captioned with the part's parameters."""
    fig, ax = figure(size=(8.8, 4.8))
    ax[0, 0].boxplot(v, whis=TUKEY_K, tick_labels=labels)
    ax[0, 0].set(xlabel=terrain_axis(labels), ylabel="take-off speed v_h (m/s)",
                 title=f"Take-off speed over random positions, mu = {mu:g} (cf. paper Fig. 7)")
    ax[0, 0].legend(handles=box_legend_handles(TUKEY_K), fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    caption(fig, part, rows)
    figures = save(fig, folder, f"{part.name}_vh_box")
    fig, ax = figure(size=(8.8, 4.8))
    ax[0, 0].boxplot(th, whis=TUKEY_K, tick_labels=labels)
    law = ax[0, 0].axhline(arccot_deg(mu), color="b", lw=1.5, label=f"arccot({mu:g}) = {arccot_deg(mu):.2f} deg")
    ax[0, 0].set(xlabel=terrain_axis(labels), ylabel="take-off angle theta_h (deg)",
                 title=f"Take-off angle over random positions, mu = {mu:g} (cf. paper Fig. 8)")
    ax[0, 0].legend(handles=[law, *box_legend_handles(TUKEY_K)], fontsize=7, loc="upper left",
                    bbox_to_anchor=(1.01, 1.0))
    caption(fig, part, rows)
    figures += save(fig, folder, f"{part.name}_theta_box")
    return figures


def _table2_lines(order: list[str], table: list[GroupStats]) -> list[str]:
    """Our Table 2 (v_h per terrain) beside the paper's."""
    lines = [f"Table 2, ours beside the paper's (v_h in m/s; range without outliers: Tukey's {TUKEY_K:g} IQR fences):",
             "", "| terrain | n | mean | std | range | outliers | paper mean | paper std | paper range |",
             "|---|---|---|---|---|---|---|---|---|"]
    for p, t in zip(order, table):
        ref = PAPER_TABLE2.get(p)
        ref_cells = " | ".join(f"{x:.4f}" for x in ref) if ref else "- | - | -"
        lines.append(f"| {t.label} | {t.n} | {t.mean:.4f} | {_fmt(t.std)} | {t.range_without_outliers:.4f} | "
                     f"{t.outliers} | {ref_cells} |")
    return lines


def _anova_row(name: str, a: Anova | None) -> str:
    if a is None:
        return f"| {name} | n/a |||||||"
    return (f"| {name} | {a.groups} | {a.n_total} | {a.ss_b:.4g} | {a.ss_w:.4g} | {_fmt(a.f, 2)} | "
            f"({a.df_b}, {a.df_w}) | {a.p:.3g} | {_fmt(a.eta2, 3)} |")


def _anova_lines(ours: Anova | None, ours_summary: Anova | None, paper: Anova) -> list[str]:
    """The ANOVA of v_h across terrains: ours from the data and from our Table 2, the paper's
    Table 2 through eqs. 22-28, and the paper's as printed."""
    return ["", "One-way ANOVA of v_h across the terrains:", "",
            "| | Q | b | SS_b | SS_w | F | df | p | eta^2 |", "|---|---|---|---|---|---|---|---|---|",
            _anova_row("ours (scipy.stats.f_oneway)", ours),
            _anova_row("ours from our Table 2 (eqs. 22-28)", ours_summary),
            _anova_row("paper's Table 2 through eqs. 22-28", paper),
            f"| paper as printed | 6 | 600 | {PAPER_ANOVA['ss_b']} | {PAPER_ANOVA['ss_w']} | {PAPER_ANOVA['f']:.2f} | "
            f"(5, 594) | {PAPER_ANOVA['p']:.3g} | {PAPER_ANOVA['eta2']} |", ""]


def _positions_claims(mu: float, order: list[str], sizes: list[float | None], table: list[GroupStats],
                      angles: list[GroupStats], within: list[float],
                      ours: Anova | None) -> tuple[dict[str, bool | None], list[str]]:
    """The paper's statements on random positions (§2.2, Fig. 8), judged; ``sizes``: the rock
    size of each terrain of ``order`` (None: flat)."""
    target = arccot_deg(mu)
    paper_keys = [p for p in order if p in PAPER_TABLE2]
    lines = []
    claims: dict[str, bool | None] = {}
    mean_ok = [abs(a.mean - target) <= ANGLE_TOL_DEG for a in angles]
    claims["angle_law"] = all(mean_ok)
    lines.append(f"- theta_h ~ arccot({mu:g}) on every terrain (paper Fig. 8): {_verdict(claims['angle_law'])}: "
                 f"the mean angle is within {ANGLE_TOL_DEG:g} deg of {target:.2f} deg on {sum(mean_ok)} of "
                 f"{len(angles)} terrains; {100 * float(np.mean(within)):.0f}% of all take-offs are.")
    significant = None if ours is None or not math.isfinite(ours.p) else ours.p < SIGNIFICANCE
    claims["significant"] = significant
    lines.append(f"- The terrains' mean v_h differ significantly (paper: F = 31.10, p = 3.51e-28): "
                 f"{_verdict(significant)}" + ("" if ours is None else f": F = {_fmt(ours.f, 2)}, p = {ours.p:.3g}."))
    minority = None if ours is None or not math.isfinite(ours.eta2) else ours.eta2 < 0.5
    claims["positions_dominate"] = minority
    lines.append(f"- Rock size explains a minority of the v_h variance and the take-off position the rest "
                 f"(paper: eta^2 = 0.208): {_verdict(minority)}" + ("" if ours is None else f": eta^2 = {_fmt(ours.eta2, 3)}."))
    if len(table) >= 2:
        spread = max(t.mean for t in table) - min(t.mean for t in table)
        narrowest = min(t.range_without_outliers for t in table)
        claims["means_closer_than_ranges"] = spread < narrowest
        lines.append(f"- The spread of the terrain means is smaller than every terrain's range without outliers "
                     f"(paper: 0.0124 < 0.0285 m/s): {_verdict(spread < narrowest)}: {spread:.4f} against "
                     f"{narrowest:.4f} m/s.")
    rocks = [(size, t.mean) for size, t in zip(sizes, table) if size is not None]
    if len(rocks) >= 3:
        mono = strictly_monotonic([m for _, m in sorted(rocks)])
        claims["no_monotonic_size_relation"] = not mono
        lines.append(f"- No monotonic relation between mean v_h and rock size (paper §2.2): {_verdict(not mono)}: "
                     f"Spearman rho of mean v_h against size = {_fmt(spearman(*zip(*sorted(rocks))), 2)}.")
    if ours is not None and math.isfinite(ours.eta2) and len(table) >= 2:
        spread = max(t.mean for t in table) - min(t.mean for t in table)
        lines.append(f"- Why eta^2 comes out as it does: it is the between-terrain share of the variance; our "
                     f"terrain means span {spread:.4f} m/s (paper 0.0124) against a pooled within-terrain "
                     f"standard deviation of {math.sqrt(ours.ms_w):.4f} m/s (paper {math.sqrt(PAPER_ANOVA['ms_w']):.4f}), "
                     f"the spread that the take-off position makes on one terrain.")
    if paper_keys and len(paper_keys) < len(PAPER_TABLE2):
        lines.append(f"- Only {len(paper_keys)} of the paper's six terrains are in this part.")
    if paper_keys:
        lines.append("- The level of our means: `config/studies/start_pose.yaml` varies how the "
                     "rover is put down, `config/studies/table2_sensitivity.yaml` the rocks' embedding and the "
                     "friction regularisation, on these positions; `docs/studies.md` gives what they change.")
    return claims, lines


_SWEEP_TITLES = {
    "brake.t_c_s": ("brake duration t_c (s)", "paper §3.1.1"),
    "brake.beta_rad_s2": ("brake deceleration beta (rad/s^2)", "paper §3.1.2"),
    "contact.youngs_modulus_pa": ("Young's modulus E (Pa)", "paper §3.1.3"),
    "contact.friction_mu": ("friction coefficient mu", "paper §3.1.4"),
}


def sweep(part, rows: list[dict], folder: pathlib.Path) -> PartReport:
    """``analysis: sweep``: the take-off against the one key of the part's grid (paper §3.1),
    with eq. 30's fit v_h = k x where asked."""
    key = next(iter(part.grid))
    series = _series(rows, key)
    if not series:
        return PartReport({"runs_ok": 0}, [], ["No successful take-offs."])
    xlabel, where = _SWEEP_TITLES.get(key, (key, "sweep"))
    fits = {s.label: proportional_fit(s.x, s.v_h) for s in series}
    fig, ax = figure(2, 2, size=(10.0, 7.0))
    panels = ((ax[0, 0], "v_h", "take-off speed v_h (m/s)"), (ax[0, 1], "theta_deg", "take-off angle theta_h (deg)"),
              (ax[1, 0], "time_s", "take-off time (s)"), (ax[1, 1], "micro", "micro-contacts before take-off (count)"))
    xs = np.concatenate([s.x for s in series])
    log_x = xs.min() > 0 and xs.max() / xs.min() >= 20
    for a, attr, ylabel in panels:
        for s in series:
            a.plot(s.x, getattr(s, attr), "o-", ms=4, label=s.label)
        a.set(xlabel=xlabel, ylabel=ylabel)
        a.ticklabel_format(axis="y", useOffset=False)
        if log_x:
            a.set_xscale("log")
            plain_log_ticks(a)
    ax[1, 1].locator_params(axis="y", integer=True)
    if part.fit == "proportional":
        line = np.linspace(0.0, xs.max(), 50)
        k_unit = f"(m/s)/({unit_of(key)})" if unit_of(key) else "m/s"
        for i, s in enumerate(series):
            k, r2 = fits[s.label]
            ax[0, 0].plot(line, k * line, ":", color="grey",
                          label="fit v_h = k x through 0 (eq. 30)" if i == 0 else "_nolegend_")
            ax[0, 0].annotate(f"k = {k:.3e} {k_unit}, R^2 = {r2:.4f}", (line[-1], k * line[-1]), fontsize=7, ha="right")
    if key == "brake.t_c_s":
        ax[1, 0].plot(np.sort(xs), np.sort(xs), "k--", lw=1, label="t = t_c (brake ends)")
    if key == "contact.friction_mu":
        grid = np.linspace(xs.min(), xs.max(), 100)
        ax[0, 1].plot(grid, arccot_deg(grid), "b-", lw=2, label="arccot(mu)")
    for a, _, _ in panels:
        # the fits' annotations sit at the upper end of their lines, v_h rising with x
        a.legend(fontsize=7, title="terrain", title_fontsize=7,
                 loc="lower right" if a is ax[0, 0] and part.fit == "proportional" else "best")
    caption(fig, part, rows, title=f"Take-off against {xlabel} ({where})", fontsize=10)
    figures = save(fig, folder, f"{part.name}_sweep")

    lines = [f"![take-off against {key}]({rel(figures[0])})", "",
             f"| terrain | {key} | v_h (m/s) | theta_h (deg) | take-off (s) | micro-contacts |", "|---|---|---|---|---|---|"]
    for s in series:
        for i in range(len(s.x)):
            lines.append(f"| {s.label} | {s.x[i]:g} | {s.v_h[i]:.5f} | {s.theta_deg[i]:.2f} | {s.time_s[i]:.4f} | {s.micro[i]} |")
    lines.append("")
    numbers: dict[str, Any] = {"key": key, "runs_ok": len(rows), "series": {}}
    for s in series:
        k, r2 = fits[s.label]
        numbers["series"][s.label] = {"k": k, "r2": r2, "theta_range_deg": float(np.ptp(s.theta_deg)),
                                      "vh_relative_range": float(np.ptp(s.v_h) / s.v_h.mean()),
                                      "rho_time": spearman(s.x, s.time_s), "rho_vh": spearman(s.x, s.v_h),
                                      "micro_contacts": s.micro.tolist()}
    if part.fit == "proportional" or key == "brake.beta_rad_s2":
        lines += ["| terrain | k (v_h = k x) | R^2 |", "|---|---|---|"]
        lines += [f"| {lbl} | {k:.4e} | {r2:.4f} |" for lbl, (k, r2) in fits.items()]
        lines.append("")
    lines += _sweep_claims(key, series, numbers["series"])
    return PartReport(numbers, figures, lines)


def _sweep_claims(key: str, series: list[Series], per: dict[str, dict]) -> list[str]:
    """The paper's §3.1 statement about the swept variable, checked series by series."""
    lines = []
    if key == "brake.t_c_s":
        for s in series:
            early = s.time_s < s.x
            start = next((i for i in range(len(s.x)) if early[i:].all()), None)
            saturated = start is not None and bool(np.all(np.abs(s.v_h[start:] / s.v_h[-1] - 1.0) <= SATURATION_REL))
            per[s.label]["saturation_t_c_s"] = None if start is None else float(s.x[start])
            per[s.label]["saturated"] = saturated
            steps = int(np.count_nonzero(np.diff(s.micro)))
            lines.append(f"- {s.label}: saturation, an early take-off before the brake ends (paper §3.1.1): "
                         f"{_verdict(saturated)}" + (f": from t_c = {s.x[start]:g} s on the rover leaves at "
                                                     f"{s.time_s[start]:.4f} s with v_h = {s.v_h[start]:.5f} m/s"
                                                     if start is not None else ": the rover leaves after the brake ends at every t_c")
                         + f"; the micro-contact count changes {steps} times along the sweep.")
    elif key == "brake.beta_rad_s2":
        for s in series:
            p = per[s.label]
            linear = p["r2"] >= LINEAR_R2
            flat = p["theta_range_deg"] <= ANGLE_TOL_DEG
            lines.append(f"- {s.label}: v_h close to proportional to beta (eq. 30): {_verdict(linear)} "
                         f"(k = {p['k']:.4e} m s, R^2 = {p['r2']:.4f}); theta_h nearly constant: {_verdict(flat)} "
                         f"(range {p['theta_range_deg']:.2f} deg).")
    elif key == "contact.youngs_modulus_pa":
        for s in series:
            p = per[s.label]
            lines.append(f"- {s.label}: E acts on v_h ({100 * p['vh_relative_range']:.1f}% range) and hardly on "
                         f"theta_h (paper §3.1.3): {_verdict(p['theta_range_deg'] <= ANGLE_TOL_DEG)} "
                         f"(theta_h range {p['theta_range_deg']:.2f} deg); take-off time against E: Spearman rho "
                         f"{_fmt(p['rho_time'], 2)}, v_h against E: {_fmt(p['rho_vh'], 2)} (paper: both first fall).")
    elif key == "contact.friction_mu":
        angle, angle_lines = _angle_claim(series)
        lines.append(f"- theta_h = arccot(mu) (paper §3.1.4): {_verdict(angle['holds'])}.")
        lines += angle_lines
        for s in series:
            p = per[s.label]
            falls = p["rho_time"] < 0 if math.isfinite(p["rho_time"]) else None
            lines.append(f"- {s.label}: take-off time falls with mu: {_verdict(falls)} "
                         f"(rho {_fmt(p['rho_time'], 2)}); v_h changes by {100 * p['vh_relative_range']:.1f}%.")
    return lines
