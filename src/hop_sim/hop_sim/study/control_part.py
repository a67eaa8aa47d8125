"""A control part's ``control`` block (``study.spec``'s docstring): its keys, their checks
(``parse_control``), and the (heading, target, method) inputs of each of its runs
(``control_points``)."""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hop_sim.control import strategy
from hop_sim.control.settings import CONTROLLER_DEFAULTS
from hop_sim.study.checks import SHOWN, StudyError, bad, number, seed_number, unknown

CONTROL_METHODS = strategy.METHODS
CONTROL_KEYS = {"targets_m", "methods", "headings_rad", "heading_seed", "follow", "beta_trial_rad_s2",
                "beta_max_rad_s2", "g_m_s2", "traverse"}
TRAVERSE_KEYS = {"tolerance_m", "max_hops"}
TRAVERSE_METHODS = ("paper", "shooting", "model", "model_rest")


@dataclass(frozen=True)
class Control:
    """A control part's targets, methods, headings and controller settings (module docstring)."""

    targets_m: tuple[float, ...]
    methods: tuple[str, ...] = ("flat", "paper", "repeated")
    headings_rad: tuple[float, ...] | None = None   # None: random, one per position
    heading_seed: int = 0
    follow: str = "touchdown"
    beta_trial_rad_s2: float = CONTROLLER_DEFAULTS["beta_trial_rad_s2"]
    beta_max_rad_s2: float = CONTROLLER_DEFAULTS["beta_max_rad_s2"]
    g_m_s2: float = 0.0
    #: traverses: (tolerance_m, max_hops); None: single hops
    traverse: tuple[float, int] | None = None

    def headings(self, terrain_seed: int, preset: str, position: int) -> tuple[float, ...]:
        if self.headings_rad is not None:
            return self.headings_rad
        rng = np.random.default_rng([self.heading_seed, terrain_seed, zlib.crc32(preset.encode()), position])
        return (float(rng.uniform(-math.pi, math.pi)),)


def parse_control(where: str, raw: Any) -> Control:
    if not isinstance(raw, Mapping):
        raise StudyError(f"{where}: must be a mapping with targets_m, methods, ...")
    unknown(where, raw, CONTROL_KEYS)
    targets = raw.get("targets_m")
    if not (isinstance(targets, list) and targets):
        raise StudyError(f"{where}.targets_m: must be a non-empty list of distances (m)")
    targets = [number(f"{where}.targets_m", t) for t in targets]
    if min(targets) <= 0 or len(set(targets)) != len(targets):
        raise bad(f"{where}.targets_m", targets, "must be distinct distances > 0 (m)")
    methods = raw.get("methods", list(Control.methods))
    if not (isinstance(methods, list) and methods):
        raise StudyError(f"{where}.methods: must be a non-empty list of distinct methods ({', '.join(CONTROL_METHODS)})")
    for method in methods:
        if not (isinstance(method, str) and method in CONTROL_METHODS):
            raise StudyError(f"{where}.methods: unknown method {SHOWN.repr(method)} "
                             f"(available: {', '.join(CONTROL_METHODS)})")
    if len(set(methods)) != len(methods):
        raise StudyError(f"{where}.methods: must be a non-empty list of distinct methods ({', '.join(CONTROL_METHODS)})")
    headings = raw.get("headings_rad", "random")
    if headings == "random":
        headings = None
    elif isinstance(headings, list) and headings:
        headings = tuple(number(f"{where}.headings_rad", h) for h in headings)
        if len(set(headings)) != len(headings):
            raise StudyError(f"{where}.headings_rad: repeats a value")
    else:
        raise bad(f"{where}.headings_rad", headings, "must be random or a non-empty list of angles (rad)")
    follow = raw.get("follow", "touchdown")
    if follow not in ("touchdown", "rest"):
        raise bad(f"{where}.follow", follow, "must be touchdown or rest")
    beta_trial = number(f"{where}.beta_trial_rad_s2", raw.get("beta_trial_rad_s2", Control.beta_trial_rad_s2))
    beta_max = number(f"{where}.beta_max_rad_s2", raw.get("beta_max_rad_s2", Control.beta_max_rad_s2))
    for key, value in (("beta_trial_rad_s2", beta_trial), ("beta_max_rad_s2", beta_max)):
        if value <= 0:
            raise StudyError(f"{where}.{key} = {value!r}: must be > 0")
    traverse = parse_traverse(f"{where}.traverse", raw["traverse"], methods) if "traverse" in raw else None
    if traverse is None and "model_rest" in methods and follow != "rest":
        raise StudyError(f"{where}.methods: model_rest aims at the rest point, so it needs follow: rest")
    return Control(targets_m=tuple(targets), methods=tuple(methods), headings_rad=headings,
                   heading_seed=seed_number(f"{where}.heading_seed", raw.get("heading_seed", 0)),
                   follow="rest" if traverse is not None else follow, beta_trial_rad_s2=beta_trial,
                   beta_max_rad_s2=beta_max, g_m_s2=number(f"{where}.g_m_s2", raw.get("g_m_s2", 0.0), minimum=0),
                   traverse=traverse)


def parse_traverse(where: str, raw: Any, methods) -> tuple[float, int]:
    if not isinstance(raw, Mapping):
        raise StudyError(f"{where}: must be a mapping with tolerance_m and max_hops")
    unknown(where, raw, TRAVERSE_KEYS)
    tolerance = number(f"{where}.tolerance_m", raw.get("tolerance_m", 0.5))
    if not tolerance > 0:
        raise StudyError(f"{where}.tolerance_m = {tolerance!r}: must be > 0")
    hops = raw.get("max_hops", 8)
    if isinstance(hops, bool) or not isinstance(hops, int) or hops < 1:
        raise bad(f"{where}.max_hops", hops, "must be an integer >= 1")
    for method in methods:
        if method not in TRAVERSE_METHODS:
            raise StudyError(f"{where}: method {method!r} does not traverse (traverse methods: "
                             f"{', '.join(TRAVERSE_METHODS)})")
    return float(tolerance), hops


def control_points(control: Control | None, terrain_seed: int, preset: str, position: int) -> Iterator[dict | None]:
    """A control part's (heading, target, method) inputs at one position; one ``None`` for
    other parts."""
    if control is None:
        yield None
        return
    settings = {"follow": control.follow, "beta_trial_rad_s2": control.beta_trial_rad_s2,
                "beta_max_rad_s2": control.beta_max_rad_s2, "g_m_s2": control.g_m_s2}
    if control.traverse is not None:
        settings["tolerance_m"], settings["max_hops"] = control.traverse
    for heading in control.headings(terrain_seed, preset, position):
        for target in control.targets_m:
            for method in control.methods:
                yield {"heading_rad": heading, "target_m": target, "method": method, **settings}
