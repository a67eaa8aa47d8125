"""The checks a study file's values go through, and the error they raise (``StudyError``):
each a one-line message naming where in the file the value is and what it must be."""

from __future__ import annotations

import math
import reprlib
import sys
from collections.abc import Mapping
from typing import Any

from hop_sim import config
from hop_sim.errors import ConfigError, HopError

#: The largest seed (terrain, positions, headings): SQLite's INTEGER, as ``terrain.seed``'s range.
MAX_SEED = 2**63 - 1
# How a value shows in a message (as ConfigError shows it): cut short when no one would type it.
SHOWN = reprlib.Repr()
SHOWN.maxstring = SHOWN.maxother = SHOWN.maxlong = 80


class StudyError(HopError, ValueError):
    """A bad study file or output folder; the message is one line."""


def bad(where: str, value: Any, allowed: str) -> StudyError:
    """``where = value: allowed``, the value cut short as ``ConfigError`` shows it."""
    return StudyError(str(ConfigError(where, value, allowed)))


def is_number(value: Any) -> bool:
    """A finite int or float (an int beyond the floats' range is not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    return abs(value) <= sys.float_info.max if isinstance(value, int) else math.isfinite(value)


def number(where: str, value: Any, *, integer: bool = False, minimum: float | None = None,
            maximum: float | None = None) -> float | int:
    ok = is_number(value) and (not integer or float(value) == int(value))
    ok = ok and (minimum is None or value >= minimum) and (maximum is None or value <= maximum)
    if not ok:
        if integer and minimum is not None and maximum is not None:
            raise bad(where, value, f"must be an integer in {minimum:d} .. {maximum:d}")
        kind = "an integer" if integer else "a finite number"
        raise bad(where, value, f"must be {kind}" + (f" >= {minimum:g}" if minimum is not None else ""))
    return int(value) if integer else float(value)


def seed_number(where: str, value: Any) -> int:
    return number(where, value, integer=True, minimum=0, maximum=MAX_SEED)


def numbers_fit(where: str, layer: Mapping[str, Any]) -> None:
    """Every number in a layer of config values (and in its lists) within the floats' range, so
    that the config's checks can compare it."""
    for key, value in layer.items():
        for item in value if isinstance(value, list) else [value]:
            if isinstance(item, int) and not isinstance(item, bool) and not is_number(item):
                raise bad(f"{where}{key}", value, "must be a finite number")


def mapping(where: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise StudyError(f"{where}: must be a mapping of config keys to values")
    flat = config.flatten(value)
    numbers_fit(f"{where}.", flat)
    return flat


def unknown(where: str, given: Mapping[str, Any], allowed: set[str]) -> None:
    extra = sorted(set(given) - allowed)
    if extra:
        raise StudyError(f"{where}: unknown key {SHOWN.repr(extra[0])} (allowed: {', '.join(sorted(allowed))})")
