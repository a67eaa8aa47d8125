"""What one part's analysis gives (``PartReport``), and how its rows' terrains are named."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hop_sim.model.rockfield import PRESETS


@dataclass
class PartReport:
    """A part's analysis: numbers (JSON), figure files (PNG + SVG) and Markdown lines."""

    numbers: dict[str, Any]
    figures: list[str]
    lines: list[str]


def rock_size_cm(cfg: dict[str, Any]) -> float | None:
    """Middle of the rock-size bin (cm) of a run's terrain; None for flat ground."""
    bin_m = PRESETS.get(cfg["terrain.preset"])
    if bin_m is None:
        return None
    return 50.0 * ((cfg["terrain.d_min_m"] or bin_m[0]) + (cfg["terrain.d_max_m"] or bin_m[1]))


def terrain_label(preset: str) -> str:
    bin_m = PRESETS.get(preset)
    return "flat" if bin_m is None else f"{100 * bin_m[0]:g}-{100 * bin_m[1]:g} cm"
