"""Configuration: ROS 2 parameter files -> flat dotted keys -> validated model objects.

Files are in ROS 2 parameter-file form (``node_name: {ros__parameters: {...}}`` or ``/**:``);
nested mappings flatten to dotted keys (``contact.friction_mu``), which are also the names of
the simulator node's ROS parameters and of ``--set key.path=value`` overrides. Every key has a
default in ``DEFAULTS``; an unknown key, a value of the wrong type, or a value out of range is a
``ConfigError`` (``hop_sim.errors``) whose one-line message names the key. ``DEFAULTS`` is the
one place a default is written: the model classes' field defaults are read from it.
"""

from __future__ import annotations

import difflib
import math
import pathlib
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import yaml

from hop_sim.errors import NO_VALUE, ConfigError

__all__ = ["DEFAULTS", "KEYS", "RPM", "SECTIONS", "did_you_mean", "flatten", "is_number", "load", "merge", "parameters_from_file",
           "parse_override", "read_yaml", "read_yaml_text", "unit_of"]

RPM = 2.0 * math.pi / 60.0
"""One revolution per minute in rad/s."""

# The paper's take-off setup (its §2.2 and Table 1; SPEC §5). Units are in the key names.
DEFAULTS: dict[str, Any] = {
    "rover.edge_m": 0.20,                  # the default hull: a cube of this edge
    "rover.vertices_m": [],                # or any convex hull: flat list x0, y0, z0, x1, ... (body axes)
    "rover.com_offset_m": [0.0, 0.0, 0.0], # centre of mass in the hull's frame
    "rover.mass_kg": 20.0,                 # whole rover, the six wheels included
    "rover.inertia_kg_m2": [],             # [] homogeneous cube; 3 principal or 9 values (about the CoM)
    "rover.flywheels.mass_kg": 1.0,
    "rover.flywheels.diameter_m": 0.20,
    "contact.youngs_modulus_pa": 4.72e5,
    "contact.poisson_ratio": 0.4,
    "contact.layer_thickness_m": 0.02,
    "contact.damping_n_s_m3": 1.0e8,
    "contact.damping_depth_m": 0.02,
    "contact.friction_mu": 0.45,
    "contact.v_eps_m_s": 1.0e-3,
    "gravity.model": "uniform",            # "uniform" or "point_mass"
    "gravity.g_m_s2": 1.0e-4,
    "gravity.body": "none",                # point_mass preset: none, kamooalewa, ryugu, bennu (gravity.BODIES)
    "gravity.gm_m3_s2": 0.0,               # point_mass: GM of the asteroid
    "gravity.radius_m": 0.0,               # point_mass: terrain origin this far above the centre
    "gravity.spin_period_s": 0.0,          # point_mass: rotation period about the north axis; 0 = none
    "gravity.latitude_deg": 90.0,          # point_mass: where the terrain sits; 90 = north pole (spin along +z)
    "brake.pair": "y",
    "brake.omega_f0_rad_s": 5000.0 * RPM,  # 5000 rpm
    "brake.beta_rad_s2": 104.72,
    "brake.t_c_s": 0.05,
    "terrain.preset": "flat",              # flat, rocks_1_2cm, ..., rocks_11_12cm (rockfield.PRESETS)
    "terrain.seed": 0,                     # seeds the rock field: same seed, same rocks
    "terrain.size_m": 2.0,                 # side of the square rock field, centred on the origin
    "terrain.alpha": 1.0,                  # exponent of the rock-size power law (eq. 18)
    "terrain.embed_fraction": 0.25,        # fraction of each rock's height below the ground
    "terrain.d_min_m": 0.0,                # rock sizes (circumscribed diameters); 0: the
    "terrain.d_max_m": 0.0,                # ... preset's bin
    "terrain.shapes": "sphere,tetrahedron,cube,octahedron,dodecahedron,icosahedron",
    "start.x_m": 0.0,
    "start.y_m": 0.0,
    "start.yaw_rad": 0.0,
    "start.placement": "settled",          # settled (at rest on what holds it) or placed (level, lowered)
    "start.clearance_m": 0.0,              # placed: this far above the first terrain body under it
    "start.rest": "coulomb",               # settled: coulomb (Coulomb friction holds it) or settle (the model settles it)
    "integrator.method": "RK45",
    "integrator.rtol": 1.0e-8,
    "integrator.atol_scale": 1.0,          # multiplies every absolute tolerance
    "integrator.max_step_s": 0.0,          # 0: unlimited
    "integrator.max_rhs_evaluations": 500000,   # a hop that needs more has stalled: error result
    "hop.max_time_s": 3000.0,              # give up following a hop after this long
    "hop.settle_speed_m_s": 1.0e-4,        # at rest: CoM speed and |omega| r below this ...
    "hop.settle_time_s": 2.0,              # ... for this long while in contact
}


_ANY = None
_POSITIVE = (0.0, float("inf"))
# What each key means (with its unit) and, where it has one, the closed range it must lie in
# (an open end, as in "> 0", is stated in the text; the model's own check is the authority).
KEYS: dict[str, tuple[str, tuple[float, float] | None]] = {
    "rover.edge_m": ("edge of the default cube hull (m), > 0", _POSITIVE),
    "rover.vertices_m": ("convex hull vertices in body axes (m): flat list x0, y0, z0, x1, ...; [] the cube", _ANY),
    "rover.com_offset_m": ("centre of mass in the hull's frame (m), inside the hull", _ANY),
    "rover.mass_kg": ("mass of the whole rover, wheels included (kg), > the wheels' mass", _POSITIVE),
    "rover.inertia_kg_m2": ("inertia about the CoM (kg m^2): [] homogeneous hull, 3 principal or 9 values", _ANY),
    "rover.flywheels.mass_kg": ("mass of each of the six flywheels (kg)", _POSITIVE),
    "rover.flywheels.diameter_m": ("diameter of each flywheel, a uniform disc (m)", _POSITIVE),
    "contact.youngs_modulus_pa": ("Young's modulus of the elastic layer, eq. 8 (Pa), > 0", _POSITIVE),
    "contact.poisson_ratio": ("Poisson's ratio of the elastic layer, eq. 8, in (0, 0.5)", (0.0, 0.5)),
    "contact.layer_thickness_m": ("thickness of the elastic layer, eq. 8 (m), > 0", _POSITIVE),
    "contact.damping_n_s_m3": ("damping coefficient per unit area, eq. 9 (N s/m^3), >= 0", _POSITIVE),
    "contact.damping_depth_m": ("penetration over which the damping ramps in, eq. 9 (m), > 0", _POSITIVE),
    "contact.friction_mu": ("Coulomb friction coefficient, eq. 11, >= 0", _POSITIVE),
    "contact.v_eps_m_s": ("sliding speed of full friction in the regularised law, eq. 11 (m/s), > 0", _POSITIVE),
    "gravity.model": ("uniform (g_m_s2 along -z) or point_mass (an asteroid's centre and spin)", _ANY),
    "gravity.g_m_s2": ("uniform gravity (m/s^2), >= 0", _POSITIVE),
    "gravity.body": ("point_mass preset: none, kamooalewa, ryugu, bennu", _ANY),
    "gravity.gm_m3_s2": ("point_mass: GM of the asteroid (m^3/s^2), >= 0", _POSITIVE),
    "gravity.radius_m": ("point_mass: the terrain origin's distance from the centre (m), >= 0", _POSITIVE),
    "gravity.spin_period_s": ("point_mass: rotation period about the north axis (s); 0 none", _POSITIVE),
    "gravity.latitude_deg": ("point_mass: latitude of the terrain (deg); 90 the north pole", (-90.0, 90.0)),
    "brake.pair": ("braked flywheel pair: body axis x, y or z", _ANY),
    "brake.omega_f0_rad_s": ("pair's speed relative to the shell before the brake (rad/s), signed", _ANY),
    "brake.beta_rad_s2": ("brake deceleration, eq. 2 (rad/s^2), >= 0", _POSITIVE),
    "brake.t_c_s": ("brake duration, eq. 2 (s), >= 0", _POSITIVE),
    "terrain.preset": ("flat, or a rock field preset rocks_1_2cm ... rocks_11_12cm", _ANY),
    "terrain.seed": ("seed of the rock field (same seed, same rocks), >= 0", (0.0, float(2**63 - 1))),
    "terrain.size_m": ("side of the square rock field centred on the origin (m), > 0", _POSITIVE),
    "terrain.alpha": ("exponent of the rock-size power law, eq. 18, > 0", _POSITIVE),
    "terrain.embed_fraction": ("fraction of each rock's height below the ground, in [0, 1)", (0.0, 1.0)),
    "terrain.d_min_m": ("smallest rock (circumscribed diameter, m); 0 the preset's bin", _POSITIVE),
    "terrain.d_max_m": ("largest rock (circumscribed diameter, m); 0 the preset's bin", _POSITIVE),
    "terrain.shapes": ("comma-separated rock shapes drawn from", _ANY),
    "start.x_m": ("start position x on the terrain (m)", _ANY),
    "start.y_m": ("start position y on the terrain (m)", _ANY),
    "start.yaw_rad": ("start yaw about +z (rad)", _ANY),
    "start.placement": ("settled (at rest on what holds it) or placed (level, lowered)", _ANY),
    "start.clearance_m": ("placed: height above the first terrain body under it (m), >= 0", _POSITIVE),
    "start.rest": ("settled: what holds the rover where it tipped: coulomb (rigid contact, Coulomb friction) "
                   "or settle (the regularised model settles it)", _ANY),
    "integrator.method": ("RK45 (Dormand-Prince, compiled steps), or SciPy's LSODA, BDF or Radau", _ANY),
    "integrator.rtol": ("relative tolerance of the integrator, in [1e-14, 1e-3]", (1e-14, 1e-3)),
    "integrator.atol_scale": ("factor on every absolute tolerance, in (0, 1e4]", (0.0, 1e4)),
    "integrator.max_step_s": ("largest integrator step (s); 0 unlimited", _POSITIVE),
    "integrator.max_rhs_evaluations": ("right-hand-side evaluations after which a hop counts as stalled, >= 1",
                                       (1.0, float(2**63 - 1))),
    "hop.max_time_s": ("give up following a hop after this much simulated time (s), > 0", _POSITIVE),
    "hop.settle_speed_m_s": ("at rest: CoM speed plus rim speed below this (m/s), > 0", _POSITIVE),
    "hop.settle_time_s": ("at rest: ... for this long, in contact (s), > 0", _POSITIVE),
}

# The first part of every key: names under these are configuration keys wherever they appear.
SECTIONS: tuple[str, ...] = tuple(dict.fromkeys(key.split(".")[0] for key in DEFAULTS))

# A key's unit, from the suffix its name ends in (the longest that fits).
_UNITS = {"_m": "m", "_kg": "kg", "_kg_m2": "kg m^2", "_pa": "Pa", "_n_s_m3": "N s/m^3", "_m_s": "m/s",
          "_m_s2": "m/s^2", "_m3_s2": "m^3/s^2", "_s": "s", "_deg": "deg", "_rad": "rad",
          "_rad_s": "rad/s", "_rad_s2": "rad/s^2"}


def unit_of(key: str) -> str:
    """The unit a key's value is in (``""``: a number without one, a name or a choice)."""
    fitting = [suffix for suffix in _UNITS if key.endswith(suffix)]
    return _UNITS[max(fitting, key=len)] if fitting else ""


def is_number(value: object) -> bool:
    """A real number as a model argument may be given: Python or NumPy, not a bool."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings as one flat dict with dotted keys."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader without aliases: a parameter or study file has no use for them, and
    a few nested aliases expand to gigabytes (a "billion laughs") before anything is checked."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            raise yaml.composer.ComposerError(None, None, "aliases (*name) are not allowed",
                                              self.peek_event().start_mark)
        return super().compose_node(parent, index)


def read_yaml(path: str | pathlib.Path) -> Any:
    """The YAML document in ``path`` (see ``read_yaml_text``)."""
    return read_yaml_text(path)[1]


def read_yaml_text(path: str | pathlib.Path) -> tuple[str, Any]:
    """The text of ``path`` and its YAML document, or ``ConfigError`` naming the file (with the
    line and column of a syntax error) when it cannot be read, is not UTF-8 text, uses aliases
    or nests deeper than Python can follow."""
    path = pathlib.Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
        return text, yaml.load(text, Loader=_Loader)
    except IsADirectoryError:
        raise ConfigError(str(path), NO_VALUE, "is a folder, not a file") from None
    except OSError as exc:
        raise ConfigError(str(path), NO_VALUE, f"cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), NO_VALUE, f"not UTF-8 text (byte {exc.start}: {exc.object[exc.start]:#04x})") from None
    except yaml.YAMLError as exc:
        raise ConfigError(_yaml_place(path, exc), NO_VALUE, f"not valid YAML ({_yaml_problem(exc)})") from None
    except RecursionError:
        raise ConfigError(str(path), NO_VALUE, "nested too deeply") from None
    except ValueError as exc:     # a tagged or huge scalar PyYAML's constructors cannot make
        raise ConfigError(str(path), NO_VALUE, f"a value cannot be read ({_first_line(exc)})") from None


def _first_line(exc: Exception) -> str:
    line = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return line if len(line) <= 100 else line[:97] + "..."


def parameters_from_file(path: str | pathlib.Path,
                         node_parameters: dict[str, Any] | None = None) -> dict[str, Any]:
    """The flat parameters of a ROS 2 parameter file (all node sections merged, in order).

    With ``node_parameters`` (a dict to fill), a section for a named node (any but ``/**``) may
    also hold that node's own parameters, names outside the configuration's ``SECTIONS``
    (``state_rate_hz`` of ``simulator:``): they go there, as ``node.name``, not into the result."""
    path = pathlib.Path(path)
    document = read_yaml(path)
    if document is None:
        return {}
    if not isinstance(document, Mapping):
        raise ConfigError(str(path), NO_VALUE, "expected 'node_name: {ros__parameters: ...}' at the top")
    flat: dict[str, Any] = {}
    for node, section in document.items():
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ConfigError(str(path), NO_VALUE, f"section '{node}' has no 'ros__parameters' mapping")
        params = section["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise ConfigError(str(path), NO_VALUE, f"'{node}.ros__parameters' must be a mapping")
        try:
            flat_params = flatten(params)
        except RecursionError:
            raise ConfigError(str(path), NO_VALUE, f"'{node}.ros__parameters' is nested too deeply") from None
        for key, value in flat_params.items():
            if node_parameters is not None and node != "/**" and key.split(".")[0] not in SECTIONS:
                node_parameters[f"{node}.{key}"] = value
            else:
                flat[key] = value
    return flat


def _yaml_place(path: pathlib.Path, exc: yaml.YAMLError) -> str:
    """``file:line:column`` of a YAML error (1-based, as editors count), or the file alone."""
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    return f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)


def _yaml_problem(exc: yaml.YAMLError) -> str:
    problem = getattr(exc, "problem", None)
    context = getattr(exc, "context", None)
    if problem:
        return f"{context}, {problem}" if context else problem
    return str(exc).splitlines()[0]


def parse_override(text: str) -> tuple[str, Any]:
    """``key.path=value`` with the value parsed as YAML (``0.75``, ``flat``, ``[1, 2]``)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set {text!r}", NO_VALUE, "expected key.path=value")
    try:
        value = yaml.load(raw, Loader=_Loader) if raw.strip() else ""
    except yaml.YAMLError:
        raise ConfigError(f"--set {key.strip()}", NO_VALUE, f"cannot parse value {raw[:40]!r}") from None
    except RecursionError:
        raise ConfigError(f"--set {key.strip()}", NO_VALUE, "value nested too deeply") from None
    except ValueError as exc:     # a tagged or huge scalar PyYAML's constructors cannot make
        raise ConfigError(f"--set {key.strip()}", NO_VALUE, f"cannot parse value {raw[:40]!r} "
                          f"({_first_line(exc)})") from None
    return key.strip(), value


def _finite_number(value: int | float) -> bool:
    """Finite, and for an integer within the float range (a 400-digit integer is not)."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _check_type(key: str, value: Any) -> Any:
    default = DEFAULTS[key]
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(key, value, "must be true or false")
        return value
    if isinstance(default, (int, float)):
        if isinstance(value, str):
            # PyYAML reads 4.72e5 (no dot in the mantissa, no exponent sign) as a string;
            # ROS 2's parameter parser reads it as a double, and so do we.
            try:
                value = float(value)
            except ValueError:
                raise ConfigError(key, value, "must be a number") from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, value, "must be a number")
        if not _finite_number(value):
            raise ConfigError(key, value, "must be finite")
        if isinstance(default, int) and not isinstance(default, bool):
            if float(value) != int(value):
                raise ConfigError(key, value, "must be an integer")
            return int(value)
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(key, value, "must be a string")
        return value
    if isinstance(default, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(key, value, "must be a list of numbers")
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not _finite_number(item):
                raise ConfigError(key, value, "must be a list of finite numbers")
        return [float(item) for item in value]
    raise ConfigError(key, NO_VALUE, "unsupported type")


def did_you_mean(key: str) -> str:
    """`` (did you mean X?)`` for the configuration key nearest an unknown ``key``, or ``""``."""
    close = difflib.get_close_matches(key, DEFAULTS, n=1, cutoff=0.75)
    if not close and "." not in key:
        # A key given without its section: the one whose last part it is.
        close = [k for k in DEFAULTS if k.rsplit(".", 1)[-1] == key][:1]
    return f" (did you mean {close[0]}?)" if close else ""


def merge(*layers: Mapping[str, Any]) -> dict[str, Any]:
    """Defaults overlaid by each layer in turn; unknown keys and wrong types are errors."""
    config = dict(DEFAULTS)
    for layer in layers:
        for key, value in layer.items():
            if key not in DEFAULTS:
                raise ConfigError(key, NO_VALUE, "unknown configuration key" + did_you_mean(key))
            config[key] = _check_type(key, value)
    return config


def load(path: str | pathlib.Path | None = None, overrides: Iterable[str] = (),
         node_parameters: dict[str, Any] | None = None) -> dict[str, Any]:
    """Defaults, then the file (if any), then ``key=value`` overrides, as a flat dict;
    ``node_parameters`` as in ``parameters_from_file`` (nodes' own parameters set aside)."""
    file_layer = parameters_from_file(path, node_parameters) if path is not None else {}
    override_layer = dict(parse_override(text) for text in overrides)
    return merge(file_layer, override_layer)
