"""Study files: many take-offs, defined in YAML, validated and expanded into runs (SPEC §5).

A study is the paper's §2.2 / §3.1 experiment, or a variant of it: a set of *parts*, each a
cartesian product of terrains x terrain seeds x take-off positions x a grid of config values,
on top of one base configuration. Every run is one take-off (``follow="takeoff"``) built by
``scenario.build``, the same path as ``hop takeoff`` and the simulator node; a control part's
runs are hops of the trial-hop strategy instead (below).

Study file schema (YAML; every key but ``name`` and ``parts`` optional)::

    name: paper                    # [A-Za-z0-9_-]+; names the default output folder out/<name>
    description: free text         # copied into the report
    config: ../takeoff.yaml        # a ROS 2 parameter file, relative to the study file
    base: {contact.friction_mu: 0.75}   # config overrides for every run (dotted or nested keys)
    output: out/paper              # default for --out (relative to the working directory)
    parts:
      - name: friction_sweep       # unique within the study, [A-Za-z0-9_-]+
        analysis: friction         # friction | positions | sweep (default sweep) | control | sensitivity
        terrains: [flat, rocks_1_2cm]   # terrain presets (rockfield.PRESETS)
        seeds: [0]                 # terrain seeds (default [0])
        set: {brake.t_c_s: 0.05}   # overrides for this part, on top of base
        grid:                      # every combination of these values is a run
          contact.friction_mu: [0.15, 0.25]
        positions: {random: 100, seed: 1, margin_m: 0.25}   # or [[x, y], [x, y, yaw], ...]
        fit: proportional          # sweep only: fit v_h = k x through the origin (eq. 30)

A part with ``analysis: control`` plays the trial-hop strategy (SPEC §6) instead of one
take-off per run; it needs a ``control`` block (``CONTROL_KEYS``; only ``targets_m`` required)::

    control:
      targets_m: [0.5, 1, 2, 5, 10]     # target hop distances (m)
      methods: [flat, paper, repeated]   # of hop_sim.control.strategy.METHODS (default: all but shooting)
      headings_rad: random               # or a list; random: one heading per position, uniform
      heading_seed: 0                    #   in [-pi, pi), seeded (seed, terrain seed, crc32(preset), i)
      follow: touchdown                  # or rest: how far each real hop is followed
      beta_trial_rad_s2: 20.0            # the controller's defaults
      beta_max_rad_s2: 1000.0
      g_m_s2: 0.0                        # eq. 31's g; 0: |gravity| at the start
      traverse: {tolerance_m: 0.5, max_hops: 8}   # optional: traverses to goals instead (below)

Each of its runs is one (start, grid point, heading, target, method) and one row of the
``control_runs`` table (``store``); the runs of one start, grid point and heading are one
task, played by ``hop_sim.control.strategy.play`` from the same settled start state (the trial hop,
each method's real hop, the repeated calibration's second hop). The flat-ground calibration of
``flat`` is a trial hop on flat ground at the origin with the part's configuration, made once
per worker and wheel direction. Method ``model_rest`` (the model planner aimed at the rest point)
needs ``follow: rest``.

With a ``traverse`` block each run is a traverse instead (``strategy.traverse``, the code behind
the controller's ``/hop_to``): from the start, to the goal ``target_m`` away along the run's
heading, hopping and re-planning until the rover rests within ``tolerance_m`` of it or
``max_hops`` hops (trial hops included) are spent; every hop is followed to rest. Its methods:
``paper`` (eqs. 30-31, re-calibrated on every hop: the paper's strategy repeated), ``shooting``,
``model`` (each hop's first touchdown aimed at the goal) and ``model_rest`` (each hop's
predicted rest). Each traverse is its own task.

A part with ``analysis: sensitivity`` asks how much of each spot's take-off depends on what the
paper's text does not fix (issue 18); it needs ``positions`` (the spots) and a ``perturb`` block,
and takes no grid::

    perturb: {poses: 4, models: 6, seed: 0}

At each spot it runs the configured take-off (pose 0, model 0) and every combination of
``poses`` pose draws with ``models`` model draws (``1 + poses x models`` runs), from the
uncertainty model of ``sim.uncertainty`` (``UNCERTAINTY``): a pose draw moves the start by up to
+-0.5 mm and +-0.05 deg in yaw and tilts the ground by up to +-0.05 deg (drawn per spot, from
``default_rng([seed, 0, terrain seed, crc32(preset), spot, pose])``); a model draw scales Young's
modulus, the damping and v_eps and picks the tolerance (drawn once for the whole part, as the
rows of a Latin hypercube seeded by ``default_rng([seed, 1])``, so that every spot and terrain
meets the same models and each parameter spans its range evenly: the design is crossed in
model, nested in pose). The rover is placed again at rest for every draw. The
run's ``perturbation`` (spot, pose and model numbers, tilt) is stored with its row; the report's
variance decomposition is ``report.sensitivity``'s.

A friction sweep (``analysis: friction``) takes a ``perturb`` block of model draws alone,
``perturb: {models: 8, seed: 0}``: each grid point runs as configured (model 0) and under each
model draw (``1 + models`` runs, at the configured pose), the same Latin hypercube as above, so
that the report can judge the sweep's conclusions under every model.

``positions`` omitted: the configured start (``start.x_m``, ``start.y_m``, ``start.yaw_rad``;
by default the terrain origin, as in the paper). ``random``: ``N`` positions uniform on the
terrain square less ``margin_m`` (default 0.25 m; at least the rover's hull radius, so the rover
fits) from each edge, at the configured yaw, drawn from ``numpy.random.default_rng`` seeded with
``(seed, terrain seed, crc32(preset))``: each terrain gets its own positions, as in the paper,
the same ones whatever the grid value, so a grid is paired across positions. ``terrain.preset``
and ``terrain.seed`` come only from ``terrains`` / ``seeds``; ``start.x_m`` / ``start.y_m`` not from
``grid``, nor from ``set`` / ``base`` when ``positions`` is given.

A study file is not a ROS 2 parameter file: its parts are a list of mappings, which ROS
parameters cannot express; its ``base`` and ``set`` hold ordinary config keys.

Validation (``load_study``) happens before any run: unknown keys in the file or in the config,
wrong types and out-of-range values (each distinct config is built with the flat terrain, which
checks every key but the rock field's; the rock field's spec is checked on its own), an empty
grid, an unknown preset, a position off the terrain, a seed over ``MAX_SEED``, an integer
beyond the floats' range, more than ``MAX_RUNS`` runs (counted before they are expanded). Errors
are ``StudyError``, one line naming the file and where in it. ``store.prepare_output`` checks the
output folder and its results database before any run.

Each run has an id, the first 16 hex digits of the SHA-256 of the canonical JSON of its inputs
(its part's name and its full merged configuration, which holds the terrain preset and seed and
the start position). Results are rows in ``<out>/results.sqlite`` (``store``), committed as each
run arrives; a rerun runs only the ids not yet there, so an interrupted study loses nothing
finished. A run that fails (an integration error, a rover that does not settle) is a row with
``ok = 0`` and the error: finished, and not run again.

Starting states (``start.placement``, as ``hop takeoff`` has them): ``settled``, on flat ground
the rover rests sunk by m g / (c_l A) (``Scenario.resting_state``, exact there) and on rocks it
is first settled at rest where it is placed (``placement.settled_state``); ``placed``, level and
lowered to ``start.clearance_m`` above the terrain (``placement.placed_state``). Each worker
(``tasks``) builds a terrain once and keeps it for the runs that follow (building the 1-2 cm
field takes seconds), and keeps settled states by everything settling depends on (the
configuration less the brake), so a sweep over the brake settles each position once.
``runner.run_study`` runs them on Dask.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
import pathlib
import re
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import qmc

from hop_sim import config, scenario
from hop_sim.errors import ConfigError
from hop_sim.model.rockfield import PRESETS, RockFieldSpec
from hop_sim.report.analyze import ANALYSES
from hop_sim.sim import uncertainty
from hop_sim.study.checks import (
    MAX_SEED,
    SHOWN,
    StudyError,
    bad,
    is_number,
    mapping,
    number,
    numbers_fit,
    seed_number,
    unknown,
)
from hop_sim.study.control_part import (
    CONTROL_KEYS,
    CONTROL_METHODS,
    TRAVERSE_KEYS,
    TRAVERSE_METHODS,
    Control,
    control_points,
    parse_control,
)

__all__ = ["CONTROL_KEYS", "CONTROL_METHODS", "MAX_RUNS", "MAX_SEED", "TRAVERSE_KEYS", "TRAVERSE_METHODS", "Control",
           "Part", "Perturb", "Positions", "Run", "Study", "StudyError", "is_number", "load_study", "run_id"]

FITS = ("none", "proportional")
DEFAULT_MARGIN_M = 0.25
#: The most runs a study may hold (all parts together), checked before they are expanded.
MAX_RUNS = 1_000_000
_NAME = re.compile(r"^[A-Za-z0-9_-]+$")
_TOP_KEYS = {"name", "description", "config", "base", "output", "parts"}
_PART_KEYS = {"name", "analysis", "terrains", "seeds", "set", "grid", "positions", "fit", "control", "perturb"}
PERTURB_KEYS = {"poses", "models", "seed"}
#: The most pose or model draws of a sensitivity part (each spot runs their product).
MAX_DRAWS = 1000
_POSITION_KEYS = {"random", "seed", "margin_m"}
# Keys a study sets through its own fields; in base / set / grid they would be ambiguous.
_TERRAIN_KEYS = ("terrain.preset", "terrain.seed")
_POSITION_CONFIG_KEYS = ("start.x_m", "start.y_m")


@dataclass(frozen=True)
class Positions:
    """Where a part's take-offs start: ``points`` (x, y and yaw, None for the configured yaw),
    or ``random`` positions, or neither (the configured start)."""

    points: tuple[tuple[float, float, float | None], ...] = ()
    random: int = 0
    seed: int = 0
    margin_m: float = DEFAULT_MARGIN_M

    def draw(self, size_m: float, terrain_seed: int, preset: str) -> list[dict[str, float]]:
        """The start overrides of each position on a terrain of side ``size_m``."""
        if self.random:
            half = 0.5 * size_m - self.margin_m
            rng = np.random.default_rng([self.seed, terrain_seed, zlib.crc32(preset.encode())])
            return [{"start.x_m": float(x), "start.y_m": float(y)} for x, y in rng.uniform(-half, half, (self.random, 2))]
        if self.points:
            return [{"start.x_m": x, "start.y_m": y, **({} if yaw is None else {"start.yaw_rad": yaw})}
                    for x, y, yaw in self.points]
        return [{}]


@dataclass(frozen=True)
class Perturb:
    """A sensitivity part's draws (module docstring): ``poses`` start poses per spot and
    ``models`` parameter sets shared by every spot, drawn with ``seed``."""

    poses: int
    models: int
    seed: int = 0

    def pose(self, cfg: dict[str, Any], terrain_seed: int, preset: str, spot: int, p: int) -> dict[str, float]:
        """Pose draw ``p`` (1 .. poses) at ``spot`` of ``cfg``'s terrain: ``uncertainty.pose_overrides``."""
        rng = np.random.default_rng([self.seed, 0, terrain_seed, zlib.crc32(preset.encode()), spot, p])
        return uncertainty.pose_overrides(cfg, rng.uniform(-1.0, 1.0, uncertainty.POSE_DRAWS))

    def model(self, cfg: dict[str, Any], m: int) -> dict[str, float]:
        """Model draw ``m`` (1 .. models), the same at every spot: row m of a Latin hypercube
        (``_hypercube``) through ``uncertainty.model_overrides``."""
        return uncertainty.model_overrides(cfg, _hypercube(self.seed, self.models)[m - 1])


@functools.lru_cache(maxsize=64)
def _hypercube(seed: int, n: int) -> np.ndarray:
    """``n`` points in [-1, 1) of the model's ``MODEL_DRAWS`` dimensions, one in each of ``n``
    equal strata of every dimension (``scipy.stats.qmc.LatinHypercube``, from
    ``default_rng([seed, 1])``): with a handful of models, each parameter still spans its range
    evenly, where independent draws can fall on one side (5 independent damping factors once
    came out 4 below 1)."""
    sampler = qmc.LatinHypercube(d=uncertainty.MODEL_DRAWS, seed=np.random.default_rng([seed, 1]))
    return 2.0 * sampler.random(n) - 1.0


@dataclass(frozen=True)
class Part:
    name: str
    analysis: str
    terrains: tuple[str, ...]
    seeds: tuple[int, ...]
    overrides: dict[str, Any]
    grid: dict[str, tuple[Any, ...]]
    positions: Positions
    fit: str = "none"
    control: Control | None = None
    perturb: Perturb | None = None


@dataclass(frozen=True)
class Run:
    """One take-off of a study: its inputs. ``overrides`` are the keys the study sets (base,
    part, grid point, terrain, position); ``config`` is the full merged configuration."""

    id: str
    part: str
    index: int
    terrain: str
    terrain_seed: int
    x_m: float
    y_m: float
    yaw_rad: float
    overrides: dict[str, Any]
    config: dict[str, Any]
    #: control runs: target_m, heading_rad, method and the part's controller settings
    control: dict[str, Any] | None = None
    #: sensitivity runs: ``spot``, ``pose``, ``model`` (0: as configured) and the ground's
    #: ``tilt_x_rad``, ``tilt_y_rad`` (``uncertainty.TILT_X``, ``TILT_Y``)
    perturbation: dict[str, Any] | None = None

    @property
    def task(self) -> str:
        """Runs with the same task are played together: a control part's runs from one start,
        grid point and heading; any other run (a traverse too) alone."""
        if self.control is None or "tolerance_m" in self.control:
            return self.id
        shared = {k: v for k, v in self.control.items() if k not in ("target_m", "method")}
        return run_id(self.part, self.config, shared)


@dataclass(frozen=True)
class Study:
    name: str
    description: str
    path: pathlib.Path
    base: dict[str, Any]
    parts: tuple[Part, ...]
    output: pathlib.Path
    runs: tuple[Run, ...] = field(repr=False)
    text: str = field(repr=False, default="")

    @property
    def varied_keys(self) -> list[str]:
        """Config keys the study sets anywhere, in first-seen order (the CSV's input columns)."""
        own = {*_TERRAIN_KEYS, *_POSITION_CONFIG_KEYS, "start.yaw_rad"}
        keys: dict[str, None] = {}
        for run in self.runs:
            keys.update(dict.fromkeys(k for k in run.overrides if k not in own))
        return list(keys)


# --- loading and validation -------------------------------------------------------------

def _positions(where: str, value: Any) -> Positions:
    if value is None:
        return Positions()
    if isinstance(value, Mapping):
        unknown(where, value, _POSITION_KEYS)
        if "random" not in value:
            raise StudyError(f"{where}: needs 'random: N' (or give a list of [x, y] points)")
        return Positions(random=number(f"{where}.random", value["random"], integer=True, minimum=1, maximum=MAX_RUNS),
                         seed=seed_number(f"{where}.seed", value.get("seed", 0)),
                         margin_m=number(f"{where}.margin_m", value.get("margin_m", DEFAULT_MARGIN_M), minimum=0))
    if isinstance(value, list) and value:
        points = []
        for i, p in enumerate(value):
            if not (isinstance(p, list) and len(p) in (2, 3)):
                raise bad(f"{where}[{i}]", p, "must be [x, y] or [x, y, yaw] (m, m, rad)")
            xs = [number(f"{where}[{i}]", c) for c in p]
            points.append((xs[0], xs[1], xs[2] if len(xs) == 3 else None))
        return Positions(points=tuple(points))
    raise StudyError(f"{where}: must be {{random: N, seed: S, margin_m: M}} or a non-empty list of [x, y] points")


def _part(where: str, raw: Any, names: set[str]) -> Part:
    if not isinstance(raw, Mapping):
        raise StudyError(f"{where}: must be a mapping")
    unknown(where, raw, _PART_KEYS)
    name = raw.get("name")
    if not (isinstance(name, str) and _NAME.match(name)):
        raise bad(f"{where}.name", name, "must be a name of letters, digits, '_' or '-'")
    if name in names:
        raise StudyError(f"{where}.name = {name!r}: another part has this name")
    where = f"{where} ({name})"
    analysis = raw.get("analysis", "sweep")
    if not (isinstance(analysis, str) and analysis in ANALYSES):
        raise bad(f"{where}.analysis", analysis, f"must be one of {', '.join(ANALYSES)}")
    terrains = raw.get("terrains")
    if not (isinstance(terrains, list) and terrains):
        raise StudyError(f"{where}.terrains: must be a non-empty list of presets ({', '.join(PRESETS)})")
    for preset in terrains:
        if not (isinstance(preset, str) and preset in PRESETS):
            raise StudyError(f"{where}.terrains: unknown preset {SHOWN.repr(preset)} (available: {', '.join(PRESETS)})")
    seeds = raw.get("seeds", [0])
    if not (isinstance(seeds, list) and seeds):
        raise StudyError(f"{where}.seeds: must be a non-empty list of integers >= 0")
    seeds = [seed_number(f"{where}.seeds", s) for s in seeds]
    overrides = mapping(f"{where}.set", raw.get("set"))
    grid = _grid(f"{where}.grid", raw["grid"]) if "grid" in raw else {}
    positions = _positions(f"{where}.positions", raw.get("positions"))
    fit = raw.get("fit", "none")
    if fit not in FITS:
        raise bad(f"{where}.fit", fit, f"must be one of {', '.join(FITS)}")
    if fit != "none" and analysis != "sweep":
        raise StudyError(f"{where}.fit: only for analysis: sweep")
    for key in _TERRAIN_KEYS:
        if key in overrides or key in grid:
            raise StudyError(f"{where}: {key} is set by terrains / seeds, not by set or grid")
    for key in _POSITION_CONFIG_KEYS:
        if key in grid or (key in overrides and "positions" in raw):
            raise StudyError(f"{where}: {key} is set by positions")
    if analysis == "sweep" and len(grid) != 1:
        raise StudyError(f"{where}: analysis: sweep needs a grid of exactly one config key")
    if analysis == "friction" and list(grid) != ["contact.friction_mu"]:
        raise StudyError(f"{where}: analysis: friction needs a grid of contact.friction_mu alone")
    if analysis == "positions":
        if grid:
            raise StudyError(f"{where}: analysis: positions takes no grid (one configuration, many positions)")
        if not positions.random:
            raise StudyError(f"{where}: analysis: positions needs positions: {{random: N, ...}}")
    if (analysis == "control") != ("control" in raw):
        raise StudyError(f"{where}: " + ("analysis: control needs a control block (targets_m, ...)" if "control" not in raw
                                         else "control: only for analysis: control"))
    control = parse_control(f"{where}.control", raw["control"]) if "control" in raw else None
    if analysis == "sensitivity" and "perturb" not in raw:
        raise StudyError(f"{where}: analysis: sensitivity needs a perturb block (poses, models, seed)")
    if "perturb" in raw and analysis not in ("sensitivity", "friction"):
        raise StudyError(f"{where}: perturb: only for analysis: sensitivity or friction")
    perturb = _perturb(f"{where}.perturb", raw["perturb"], analysis) if "perturb" in raw else None
    if perturb is not None and analysis == "sensitivity":
        if grid:
            raise StudyError(f"{where}: analysis: sensitivity takes no grid (one configuration, spots x draws)")
        if not (positions.random or positions.points):
            raise StudyError(f"{where}: analysis: sensitivity needs positions (random: N or a list of spots)")
    if control is not None:
        for key in ("brake.beta_rad_s2", "brake.pair"):
            if key in grid:
                raise StudyError(f"{where}: {key} is chosen by the controller in analysis: control, not by grid")
    return Part(name, analysis, tuple(terrains), tuple(seeds), overrides, grid, positions, fit, control, perturb)


def _perturb(where: str, raw: Any, analysis: str) -> Perturb:
    """A sensitivity part's poses and models, or a friction sweep's models (poses 0)."""
    keys = ("poses", "models") if analysis == "sensitivity" else ("models",)
    if not isinstance(raw, Mapping):
        raise StudyError(f"{where}: must be a mapping with {' and '.join(keys)} and seed")
    if analysis != "sensitivity" and "poses" in raw:
        raise StudyError(f"{where}.poses: a friction sweep draws models only, at the configured pose "
                         "(pose draws are for analysis: sensitivity)")
    unknown(where, raw, PERTURB_KEYS)
    counts = {"poses": 0}
    for key in keys:
        if key not in raw:
            raise StudyError(f"{where}: needs {key}: N (draws, 2 .. {MAX_DRAWS})")
        counts[key] = number(f"{where}.{key}", raw[key], integer=True, minimum=2, maximum=MAX_DRAWS)
    return Perturb(counts["poses"], counts["models"], seed_number(f"{where}.seed", raw.get("seed", 0)))


def _grid(where: str, raw: Any) -> dict[str, tuple[Any, ...]]:
    if not isinstance(raw, Mapping):
        raise StudyError(f"{where}: must be a mapping of config keys to non-empty lists of values")
    if not raw:
        raise StudyError(f"{where}: empty; give at least one config key with a list of values")
    grid: dict[str, tuple[Any, ...]] = {}
    for key, values in raw.items():
        if isinstance(values, list) and not values:
            raise StudyError(f"{where}.{key}: empty; must be a non-empty list of values")
        if not isinstance(values, list):
            raise bad(f"{where}.{key}", values, "must be a non-empty list of values")
        if len(set(map(repr, values))) != len(values):
            raise StudyError(f"{where}.{key}: repeats a value")
        grid[str(key)] = tuple(values)
    numbers_fit(f"{where}.", {key: list(values) for key, values in grid.items()})
    return grid


def run_id(part: str, cfg: Mapping[str, Any], control: Mapping[str, Any] | None = None, *,
           perturbation: Mapping[str, Any] | None = None) -> str:
    """The id of a run: its inputs, hashed (see the module docstring)."""
    inputs = {"part": part, "config": dict(cfg)}
    if control is not None:
        inputs["control"] = dict(control)
    if perturbation is not None:
        inputs["perturbation"] = dict(perturbation)
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _check_rock_field(where: str, cfg: Mapping[str, Any]) -> None:
    """The rock field's spec (cheap: no rocks are drawn), as ``terrain.make_terrain`` builds it."""
    bin_m = PRESETS[cfg["terrain.preset"]]
    if bin_m is None:
        return
    shapes = tuple(name.strip() for name in cfg["terrain.shapes"].split(","))
    try:
        RockFieldSpec(d_min_m=cfg["terrain.d_min_m"] or bin_m[0], d_max_m=cfg["terrain.d_max_m"] or bin_m[1],
                      alpha=cfg["terrain.alpha"], size_m=cfg["terrain.size_m"],
                      embed_fraction=cfg["terrain.embed_fraction"], shapes=shapes, name=cfg["terrain.preset"])
    except ValueError as exc:
        raise StudyError(f"{where}: {str(exc).splitlines()[0]}") from None


def load_study(path: str | pathlib.Path) -> Study:
    """Read and validate a study file and expand it into its runs; ``StudyError`` if bad."""
    path = pathlib.Path(path)
    try:
        text, document = config.read_yaml_text(path)
    except ConfigError as exc:
        raise StudyError(str(exc)) from None
    if not isinstance(document, Mapping):
        raise StudyError(f"{path}: expected a mapping with name and parts at the top")
    unknown(str(path), document, _TOP_KEYS)
    name = document.get("name")
    if not (isinstance(name, str) and _NAME.match(name)):
        raise bad(f"{path}: name", name, "must be a name of letters, digits, '_' or '-'")
    description = document.get("description", "")
    if not isinstance(description, str):
        raise StudyError(f"{path}: description: must be text")
    output = document.get("output", f"out/{name}")
    if not isinstance(output, str) or not output or "\0" in output:
        raise bad(f"{path}: output", output, "must be a folder path")
    file_layer: dict[str, Any] = {}
    if document.get("config") is not None:
        if not isinstance(document["config"], str) or "\0" in document["config"]:
            raise bad(f"{path}: config", document["config"], "must be the path of a ROS 2 parameter file")
        try:
            file_layer = config.parameters_from_file(path.parent / document["config"])
        except ConfigError as exc:
            raise StudyError(f"{path}: config: {exc}") from None
        numbers_fit(f"{path}: config: ", file_layer)
    base = mapping(f"{path}: base", document.get("base"))
    for key in _TERRAIN_KEYS:
        if key in base:
            raise StudyError(f"{path}: base: {key} is set by each part's terrains / seeds")
    raw_parts = document.get("parts")
    if not (isinstance(raw_parts, list) and raw_parts):
        raise StudyError(f"{path}: parts: must be a non-empty list")
    parts: list[Part] = []
    for i, raw in enumerate(raw_parts):
        parts.append(_part(f"{path}: parts[{i}]", raw, {p.name for p in parts}))
    total = sum(_run_count(part) for part in parts)
    if total > MAX_RUNS:
        raise StudyError(f"{path}: parts: {total} runs; a study holds at most {MAX_RUNS} (split it into several)")
    study = Study(name=name, description=description.strip(), path=path, base=base, parts=tuple(parts),
                  output=pathlib.Path(output), runs=(), text=text)
    runs = tuple(_expand(study, file_layer))
    seen: dict[str, Run] = {}
    for run in runs:
        if run.id in seen:
            raise StudyError(f"{path}: parts ({run.part}): run {run.index} has the same inputs as run "
                             f"{seen[run.id].index} (a repeated grid value or position)")
        seen[run.id] = run
    return dataclasses.replace(study, runs=runs)


def _run_count(part: Part) -> int:
    """How many runs ``part`` expands into (``_expand``), without expanding it."""
    positions = part.positions.random or len(part.positions.points) or 1
    count = len(part.terrains) * len(part.seeds) * positions * math.prod(len(v) for v in part.grid.values())
    if part.control is not None:
        headings = 1 if part.control.headings_rad is None else len(part.control.headings_rad)
        count *= headings * len(part.control.targets_m) * len(part.control.methods)
    if part.perturb is not None:
        count *= 1 + max(part.perturb.poses, 1) * part.perturb.models
    return count


def _expand(study: Study, file_layer: dict[str, Any]) -> Iterator[Run]:
    """Every run of the study, validated, in part, terrain, seed, position, grid order."""
    checked: dict[str, float] = {}   # validated non-terrain configs -> the rover's hull radius
    for i, part in enumerate(study.parts):
        where = f"{study.path}: parts[{i}] ({part.name})"
        layer = {**study.base, **part.overrides}
        points = itertools.product(*part.grid.values())
        grid_points = [dict(zip(part.grid, values)) for values in points]
        index = 0
        for preset, seed in itertools.product(part.terrains, part.seeds):
            try:
                terrain_cfg = config.merge(file_layer, layer, {"terrain.preset": preset, "terrain.seed": seed})
            except ConfigError as exc:
                raise StudyError(f"{where}: {exc}") from None
            _check_rock_field(where, terrain_cfg)
            _check_room(where, terrain_cfg, part.positions)
            for p, start in enumerate(part.positions.draw(terrain_cfg["terrain.size_m"], seed, preset)):
                for point in grid_points:
                    overrides = {**layer, **point, "terrain.preset": preset, "terrain.seed": seed, **start}
                    try:
                        cfg = config.merge(file_layer, overrides)
                    except ConfigError as exc:
                        raise StudyError(f"{where}: {exc}") from None
                    radius = _validate(where, cfg, checked)
                    _check_position(where, cfg, radius, part.positions)
                    if part.perturb is not None:
                        for run in _perturbed(where, part, file_layer, overrides, cfg, p, index):
                            yield run
                            index += 1
                        continue
                    for control in control_points(part.control, seed, preset, p):
                        yield Run(id=run_id(part.name, cfg, control), part=part.name, index=index, terrain=preset,
                                  terrain_seed=seed, x_m=cfg["start.x_m"], y_m=cfg["start.y_m"],
                                  yaw_rad=cfg["start.yaw_rad"], overrides=overrides, config=cfg, control=control)
                        index += 1


def _perturbed(where: str, part: Part, file_layer: dict[str, Any], overrides: dict[str, Any], cfg: dict[str, Any],
               spot: int, index: int) -> Iterator[Run]:
    """A perturbed part's runs at one spot and grid point (``cfg``): the configured one (pose 0,
    model 0), then every pose draw with every model draw (with no pose draws, every model draw
    at pose 0). The tilt is not a configuration key: it is the run's ``perturbation``, and part
    of its id."""
    if part.perturb.poses and cfg["gravity.model"] != "uniform":
        raise StudyError(f"{where}: analysis: sensitivity tilts uniform gravity only; gravity.model = "
                         f"{cfg['gravity.model']!r}")
    preset, terrain_seed = cfg["terrain.preset"], cfg["terrain.seed"]
    models = [part.perturb.model(cfg, m) for m in range(1, part.perturb.models + 1)]
    poses = [(p, part.perturb.pose(cfg, terrain_seed, preset, spot, p)) for p in range(1, part.perturb.poses + 1)]
    draws = [(0, 0, {}, {})] + [(p, m, pose, models[m - 1])
                                for p, pose in (poses or [(0, {})]) for m in range(1, part.perturb.models + 1)]
    for p, m, pose, model in draws:
        moved, (tilt_x, tilt_y) = uncertainty.split_tilt(pose)
        mine = {**overrides, **moved, **model}
        try:
            member = config.merge(file_layer, mine)
        except ConfigError as exc:
            raise StudyError(f"{where}: {exc}") from None
        perturbation = {"spot": spot, "pose": p, "model": m, "tilt_x_rad": tilt_x, "tilt_y_rad": tilt_y}
        yield Run(id=run_id(part.name, member, perturbation=perturbation), part=part.name, index=index,
                  terrain=preset, terrain_seed=terrain_seed, x_m=member["start.x_m"], y_m=member["start.y_m"],
                  yaw_rad=member["start.yaw_rad"], overrides=mine, config=member, perturbation=perturbation)
        index += 1


def _validate(where: str, cfg: dict[str, Any], checked: dict[str, float]) -> float:
    """Build ``cfg`` on flat ground (every key's checks but the rock field's, which
    ``_check_rock_field`` covers); returns the rover's hull radius."""
    flat = {**cfg, "terrain.preset": "flat", "terrain.seed": 0, "start.x_m": 0.0, "start.y_m": 0.0}
    key = json.dumps(flat, sort_keys=True)
    if key not in checked:
        try:
            checked[key] = scenario.build(flat).simulation.hull_radius_m
        except ConfigError as exc:
            raise StudyError(f"{where}: {exc}") from None
    return checked[key]


def _check_position(where: str, cfg: dict[str, Any], radius: float, positions: Positions) -> None:
    if positions.random and positions.margin_m < radius:
        raise StudyError(f"{where}.positions.margin_m = {positions.margin_m:g}: must be at least the rover's "
                         f"hull radius {radius:.3f} m, so that the rover fits on the terrain")
    if PRESETS[cfg["terrain.preset"]] is None:
        return
    limit = 0.5 * cfg["terrain.size_m"] - radius
    for key in ("start.x_m", "start.y_m"):
        if abs(cfg[key]) > limit:
            raise StudyError(f"{where}: {key} = {cfg[key]:g}: off the terrain; the rover fits for |{key}| <= {limit:.3f}")


def _check_room(where: str, cfg: dict[str, Any], positions: Positions) -> None:
    """Random positions need room on the terrain square, less their margin (flat ground too)."""
    if positions.random and 0.5 * cfg["terrain.size_m"] - positions.margin_m <= 0:
        raise StudyError(f"{where}.positions.margin_m = {positions.margin_m:g}: leaves no room on the "
                         f"{cfg['terrain.size_m']:g} m terrain")
