"""Where eq. 31 is wrong: landing errors of eq. 31 and of the shooting planner on rotating bodies.

    python benchmarks/bench_rotating.py [--targets 0.5 1 2 ...] [--rigid] [--rigid-max-target M]

Cases: flat uniform gravity (1e-4 m/s^2, the paper's) for reference, and each body of
``hop_sim.model.gravity.BODIES`` at its north pole and at its equator, hopping east and west there
(at the pole every heading is alike). In each case a trial hop of the rigid rover at
beta_trial = 20 rad/s^2 in that field (the paper's setup otherwise: flat ground, mu = 0.45,
y pair at 5000 rpm, t_c = 0.05 s) calibrates k = v_h / beta_trial, theta_h and the take-off
point (eq. 30). Then, for each target distance, beta from

- ``eq31 g``: eq. 31 with the surface gravity GM / R^2 (the paper's method as a user applies it);
- ``eq31 g_eff``: eq. 31 with the effective vertical gravity at the take-off point (gravity
  plus centrifugal, which a rover at rest would measure);
- ``shooting``: ``planner.plan_hop_shooting`` (the ballistic flight integrated in the field).

Truth, first: the centre of mass's ballistic flight (``hop_sim.sim.ballistic.fly``) from the
take-off point at k beta, until it is back at its take-off height; the table gives its
landing distance and its error against the target. The shooting planner's error there is its
solver tolerance by construction; eq. 31's is the error of its flat, uniform, non-rotating
ballistics. ``lateral`` is the shooting flight's landing offset across the heading (Coriolis
drift, which no choice of beta removes).

Truth, second (with ``--rigid``, for targets up to ``--rigid-max-target``, 10 m): the
rigid-body simulation of the real hop from the same start (``scenario.build(cfg).run(
"touchdown")``, the flight integrated in the point-mass field) for eq. 31 (surface g) and the
shooting beta: its first-touchdown distance. It adds to both planners alike the take-off
model's error (v_h is not exactly proportional to beta, eq. 30) and the hull touching down
before the centre of mass is back at its take-off height. Each such hop gets 400,000
right-hand-side evaluations; the tumbling gyrostat's flight near a pole can need more (then
the cell says ``stalled``), and the wall time per hop is printed.
"""

import argparse
import math
import time

import numpy as np

from hop_sim import config, scenario
from hop_sim.control.planner import PlanError, calibrate, plan_hop, plan_hop_shooting, takeoff_velocity
from hop_sim.model.gravity import BODIES
from hop_sim.sim.ballistic import effective_acceleration, fly

BETA_TRIAL = 20.0
BETA_MAX = 1000.0
OMEGA_F0 = 5000.0 * 2.0 * math.pi / 60.0
T_C = 0.05
RIGID_BUDGET = 400_000
HEADINGS = {"east": (0.0, 1.0), "west": (math.pi, -1.0)}  # heading, sign of omega_f0 (y pair)


def cases():
    yield "flat, uniform 1e-4", [], "east"
    for body in BODIES:
        yield f"{body}, pole", ["gravity.model=point_mass", f"gravity.body={body}"], "east"
        for heading in HEADINGS:
            yield (f"{body}, equator", ["gravity.model=point_mass", f"gravity.body={body}",
                                        "gravity.latitude_deg=0"], heading)


def rigid_hop(overrides, heading, beta, follow):
    """The rigid rover's hop at ``beta`` from the configured start, and its wall time."""
    _, sign = HEADINGS[heading]
    cfg = config.load(None, [*overrides, f"brake.beta_rad_s2={beta!r}", f"brake.omega_f0_rad_s={sign * OMEGA_F0!r}",
                             "hop.max_time_s=50000", f"integrator.max_rhs_evaluations={RIGID_BUDGET}"])
    start = time.perf_counter()
    result = scenario.build(cfg).run(follow)
    return result, time.perf_counter() - start


def pct(value, target, behind=False):
    return f"{value:.3f} ({100.0 * (value - target) / target:+.1f}%){', behind' if behind else ''}"


def behind(start, end, direction):
    """Whether ``end`` lies behind ``start`` along the heading (a hop turned back by Coriolis)."""
    return float(np.array([math.cos(direction), math.sin(direction)]) @ (np.array(end[0:2]) - np.array(start[0:2]))) < 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=float, nargs="+", default=[0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0])
    parser.add_argument("--rigid", action="store_true", help="also simulate the real hops with the rigid rover")
    parser.add_argument("--rigid-max-target", type=float, default=10.0, metavar="M",
                        help="simulate the rigid rover's hops only up to this target (m)")
    args = parser.parse_args()

    rows, notes, plan_times, rigid_times = [], [], [], []
    for name, overrides, heading in cases():
        cfg = config.load(None, overrides)
        gravity = scenario.gravity_from_config(cfg)
        start = scenario.build(cfg).start_state()
        g_up = float(effective_acceleration(gravity, start[0:3])[2])
        if g_up >= 0.0:
            notes.append(f"{name}: the centrifugal acceleration exceeds gravity (effective g = {g_up:+.3g} m/s^2 "
                         "upwards): no rover rests there, no hop comes back; skipped")
            continue
        trial, _ = rigid_hop(overrides, heading, BETA_TRIAL, "takeoff")
        if not trial.ok:
            raise RuntimeError(f"{name} {heading}: trial hop failed: {trial.error}")
        t = trial.takeoff
        cal = calibrate(t.v_h_m_s, BETA_TRIAL, t.theta_h_rad, t.position_m[0], t.position_m[1], t.position_m[2])
        r0 = np.array(t.position_m)
        g_surface = (float(np.linalg.norm(gravity.acceleration(start[0:3]))) if "uniform" in name
                     else BODIES[cfg["gravity.body"]].gm_m3_s2 / BODIES[cfg["gravity.body"]].radius_m ** 2)
        direction, _ = HEADINGS[heading]
        notes.append(f"{name} {heading}: k = {cal.k_m_s:.5e} m s, theta_h = {math.degrees(cal.theta_h_rad):.3f} deg, "
                     f"take-off height {cal.z_m:.4f} m; g = {g_surface:.4g}, g_eff = {-g_up:.4g} m/s^2, "
                     f"|Omega| = {float(np.linalg.norm(gravity.spin_rad_s)):.4g} rad/s")
        for target in args.targets:
            row = {"case": name, "heading": heading, "target": target}
            betas = {}
            for label, g in (("eq31 g", g_surface), ("eq31 g_eff", -g_up)):
                try:
                    betas[label] = plan_hop(target, cal, g, BETA_MAX, OMEGA_F0, T_C).beta_rad_s2
                except PlanError as exc:
                    row[label] = f"refused: {exc}"
            clock = time.perf_counter()
            try:
                betas["shooting"] = plan_hop_shooting(target, cal, gravity, BETA_MAX, OMEGA_F0, T_C,
                                                      direction).beta_rad_s2
            except PlanError as exc:
                row["shooting"] = f"refused: {exc}"
            plan_times.append(time.perf_counter() - clock)
            for label, beta in betas.items():
                end = fly(r0, takeoff_velocity(cal.k_m_s * beta, cal.theta_h_rad, direction, gravity, r0), gravity)
                row[label] = "no landing" if end is None else pct(end.distance_m, target,
                                                                    behind(r0, end.position_m, direction))
                row[f"{label} beta"] = beta
                if label == "shooting" and end is not None:
                    across = np.array([-math.sin(direction), math.cos(direction)])
                    row["lateral"] = float(across @ (np.array(end.position_m[0:2]) - r0[0:2]))
                    row["flight"] = end.flight_time_s
                if (args.rigid and target <= args.rigid_max_target and end is not None
                        and label in ("eq31 g", "shooting")):
                    hop, wall = rigid_hop(overrides, heading, beta, "touchdown")
                    rigid_times.append((f"{name} {heading} {target:g} m {label}", wall, hop))
                    row[f"rigid {label}"] = (pct(hop.touchdown.distance_m, target,
                                                 behind(r0, hop.touchdown.position_m, direction))
                                             if hop.ok else "stalled")
            rows.append(row)

    for note in notes:
        print(note)
    print()
    columns = ["case", "heading", "target", "eq31 g beta", "eq31 g", "eq31 g_eff", "shooting beta", "shooting",
               "lateral", "flight"] + (["rigid eq31 g", "rigid shooting"] if args.rigid else [])
    titles = {"target": "target m", "eq31 g beta": "beta eq31 g", "eq31 g": "eq31 g: lands m (err)",
              "eq31 g_eff": "eq31 g_eff: lands m (err)", "shooting beta": "beta shooting",
              "shooting": "shooting: lands m (err)", "lateral": "lateral m", "flight": "flight s",
              "rigid eq31 g": "rigid, eq31 g: touchdown m (err)", "rigid shooting": "rigid, shooting: touchdown m (err)"}
    print("| " + " | ".join(titles.get(c, c) for c in columns) + " |")
    print("|" + "---|" * len(columns))
    for row in rows:
        cells = []
        for c in columns:
            value = row.get(c, "")
            if c.endswith("beta") and isinstance(value, float):
                value = f"{value:.3f}"
            elif c in ("lateral", "flight") and isinstance(value, float):
                value = f"{value:+.3f}" if c == "lateral" else f"{value:.0f}"
            elif isinstance(value, str) and value.startswith("refused"):
                value = "refused"
            cells.append(str(value))
        print("| " + " | ".join(cells) + " |")
    print()
    refusals = sorted({f"{row['case']} {row['heading']} {row['target']:g} m, {label}: {row[label][9:]}"
                       for row in rows for label in ("eq31 g", "eq31 g_eff", "shooting")
                       if isinstance(row.get(label), str) and row[label].startswith("refused")})
    for line in refusals:
        print(f"refused: {line}")
    print(f"shooting planner: {len(plan_times)} plans, median {1e3 * float(np.median(plan_times)):.1f} ms, "
          f"max {1e3 * max(plan_times):.1f} ms per plan")
    if rigid_times:
        walls = [wall for _, wall, _ in rigid_times]
        done = [hop for _, _, hop in rigid_times if hop.ok]
        print(f"rigid-body real hops: {len(walls)}, median {float(np.median(walls)):.2f} s, max {max(walls):.2f} s "
              f"wall per hop to first touchdown; {len(walls) - len(done)} stalled at {RIGID_BUDGET} rhs evaluations")
        for label, wall, hop in rigid_times:
            flown = f"touchdown at {hop.touchdown.time_s:.0f} s" if hop.ok else hop.error
            print(f"  {label}: {wall:.2f} s wall, {hop.rhs_evaluations} rhs evaluations, {flown}")

if __name__ == "__main__":
    main()
