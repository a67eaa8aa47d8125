"""Variance decomposition of a sensitivity study (issue 18): sums of squares of a balanced design
with terrains, spots nested in terrains, poses nested in spots, and models crossed with all three.

The data are ``y[t, s, p, m]``: terrain ``t``, spot ``s`` of that terrain, pose draw ``p`` at
that spot, model draw ``m`` (the same models at every spot). With bars for means over the
indices left out (``y_ts`` the mean over p and m of terrain t's spot s, and so on), the
deviation from the grand mean splits into seven orthogonal parts::

    y - y_    = (y_t - y_)                          terrain
              + (y_ts - y_t)                        spot within terrain
              + (y_tsp - y_ts)                      pose within spot
              + (y_m - y_)                          model
              + (y_tm - y_t - y_m + y_)             model x terrain
              + (y_tsm - y_ts - y_tm + y_t)         model x spot
              + (y - y_tsp - y_tsm + y_ts)          model x pose (the residual)

and, the design being balanced, the sums of squares of the parts over every cell add up to the
total sum of squares ``sum (y - y_)^2`` exactly (to rounding). A part's *share* is its sum of
squares over the total: the fraction of the spread of y that goes with it, as the paper's eta^2
(eq. 29) is the terrains' share of its one-way design. For one terrain the terrain parts are 0.

The shares are those of the sample, not estimates of variance components: with few draws a
nested part also carries some of the spread below it (the spot means hold 1 / P of the pose
variance, 1 / P of the model x spot one and 1 / (P M) of the residual, and so on), which ``components`` removes by the expected mean squares of the
random-effects model (method of moments, negative estimates set to 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The parts, in the order above.
PARTS = ("terrain", "spot", "pose", "model", "model_x_terrain", "model_x_spot", "model_x_pose")


@dataclass(frozen=True)
class Decomposition:
    """Sums of squares of ``y`` (shape ``(T, S, P, M)``) by part (``PARTS``), their total and
    degrees of freedom."""

    shape: tuple[int, int, int, int]
    sums: dict[str, float]
    total: float
    dof: dict[str, int]

    @property
    def shares(self) -> dict[str, float]:
        """Each part's sum of squares over the total (all 0 when the total is)."""
        return {k: (v / self.total if self.total > 0.0 else 0.0) for k, v in self.sums.items()}

    def components(self) -> dict[str, float]:
        """Variance components of the random-effects model, from the mean squares: each part's
        mean square less that of the part nested under it with the same multiplier, over the
        number of cells per level (method of moments; a negative estimate is 0)."""
        t, s, p, m = self.shape
        ms = {k: (self.sums[k] / self.dof[k] if self.dof[k] > 0 else 0.0) for k in PARTS}
        pose_x_model = ms["model_x_pose"]
        comp = {"model_x_pose": pose_x_model,
                "model_x_spot": (ms["model_x_spot"] - pose_x_model) / p,
                "pose": (ms["pose"] - pose_x_model) / m}
        comp["spot"] = (ms["spot"] - ms["pose"] - ms["model_x_spot"] + pose_x_model) / (p * m)
        if t == 1:  # one terrain: no terrain part, and the model's mean square stands over model x spot
            comp["model_x_terrain"] = comp["terrain"] = 0.0
            comp["model"] = (ms["model"] - ms["model_x_spot"]) / (s * p)
        else:
            comp["model_x_terrain"] = (ms["model_x_terrain"] - ms["model_x_spot"]) / (s * p)
            comp["model"] = (ms["model"] - ms["model_x_terrain"]) / (t * s * p)
            comp["terrain"] = (ms["terrain"] - ms["spot"] - ms["model_x_terrain"] + ms["model_x_spot"]) / (s * p * m)
        return {k: max(0.0, float(comp[k])) for k in PARTS}


def decompose(y) -> Decomposition:
    """The decomposition of ``y``, an array ``(T, S, P, M)`` of finite numbers with at least
    one level of each index; ``ValueError`` otherwise."""
    y = np.asarray(y, dtype=float)
    if y.ndim != 4 or min(y.shape) < 1:
        raise ValueError(f"y: shape {y.shape}; must be (terrains, spots, poses, models), each at least 1")
    if not np.all(np.isfinite(y)):
        raise ValueError("y: holds a value that is not finite")
    t, s, p, m = y.shape
    grand = y.mean()
    y_t = y.mean(axis=(1, 2, 3), keepdims=True)
    y_ts = y.mean(axis=(2, 3), keepdims=True)
    y_tsp = y.mean(axis=3, keepdims=True)
    y_m = y.mean(axis=(0, 1, 2), keepdims=True)
    y_tm = y.mean(axis=(1, 2), keepdims=True)
    y_tsm = y.mean(axis=2, keepdims=True)
    parts = {"terrain": y_t - grand, "spot": y_ts - y_t, "pose": y_tsp - y_ts, "model": y_m - grand,
             "model_x_terrain": y_tm - y_t - y_m + grand, "model_x_spot": y_tsm - y_ts - y_tm + y_t,
             "model_x_pose": y - y_tsp - y_tsm + y_ts}
    sums = {k: float((np.broadcast_to(v, y.shape) ** 2).sum()) for k, v in parts.items()}
    dof = {"terrain": t - 1, "spot": t * (s - 1), "pose": t * s * (p - 1), "model": m - 1,
           "model_x_terrain": (t - 1) * (m - 1), "model_x_spot": t * (s - 1) * (m - 1),
           "model_x_pose": t * s * (p - 1) * (m - 1)}
    return Decomposition((t, s, p, m), sums, float(((y - grand) ** 2).sum()), dof)
