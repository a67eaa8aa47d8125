"""A configured hop: config dict -> rover, contact, terrain, gravity, brake and start state.

This is the one way every front end (``hop takeoff``, the simulator node, studies) turns a
configuration into a simulation; they differ only in what they do with the ``HopResult``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hop_sim.errors import NO_VALUE, ConfigError, SimulationError
from hop_sim.model.attitude import quat_from_rotvec, rotation_matrix
from hop_sim.model.contact import ContactParams
from hop_sim.model.flywheel import BrakeCommand, FlywheelSet
from hop_sim.model.geometry import GeometryError
from hop_sim.model.gravity import BODIES, GravityModel, PointMassGravity, UniformGravity
from hop_sim.model.rover import RoverModel
from hop_sim.model.terrain import FlatTerrain, RockTerrain, make_terrain
from hop_sim.sim.ballistic import effective_acceleration
from hop_sim.sim.dynamics import STATE_SIZE, at_rest
from hop_sim.sim.hop import HopResult, HopSettings, HopSimulation, IntegratorSettings
from hop_sim.sim.placement import REST_TESTS, placed_state, settled_state
from hop_sim.sim.validity import rest_problem


def rover_from_config(cfg: dict[str, Any]) -> RoverModel:
    wheels = FlywheelSet(mass_kg=cfg["rover.flywheels.mass_kg"],
                         diameter_m=cfg["rover.flywheels.diameter_m"])
    flat = cfg["rover.vertices_m"]
    if flat and len(flat) % 3:
        raise ConfigError("rover.vertices_m", NO_VALUE, f"{len(flat)} numbers, must be x, y, z triples")
    vertices = np.reshape(flat, (-1, 3)) if flat else None
    inertia = cfg["rover.inertia_kg_m2"]
    if len(inertia) == 3:
        inertia = np.diag(inertia)
    elif len(inertia) == 9:
        inertia = np.reshape(inertia, (3, 3))
    elif inertia:
        raise ConfigError("rover.inertia_kg_m2", NO_VALUE, f"{len(inertia)} numbers, must be 3 (principal) or 9")
    else:
        inertia = None
    return RoverModel(mass_kg=cfg["rover.mass_kg"], edge_m=cfg["rover.edge_m"], vertices_m=vertices,
                      com_offset_m=cfg["rover.com_offset_m"], inertia_kg_m2=inertia, flywheels=wheels)


def contact_from_config(cfg: dict[str, Any]) -> ContactParams:
    return ContactParams(
        youngs_modulus_pa=cfg["contact.youngs_modulus_pa"], poisson_ratio=cfg["contact.poisson_ratio"],
        layer_thickness_m=cfg["contact.layer_thickness_m"], damping_n_s_m3=cfg["contact.damping_n_s_m3"],
        damping_depth_m=cfg["contact.damping_depth_m"], friction_mu=cfg["contact.friction_mu"],
        v_eps_m_s=cfg["contact.v_eps_m_s"])


def gravity_from_config(cfg: dict[str, Any]) -> GravityModel:
    """``gravity.model = uniform``: ``g_m_s2`` along -z. ``point_mass``: the field of
    ``PointMassGravity.on_surface`` (terrain on a sphere at ``latitude_deg``, z radial up, x
    east, y north), with ``gm_m3_s2``, ``radius_m`` and ``spin_period_s`` given, or filled
    from ``gravity.body`` (``gravity.BODIES``), in which case those three keys stay 0."""
    model, body = cfg["gravity.model"], cfg["gravity.body"]
    if body != "none" and body not in BODIES:
        raise ConfigError("gravity.body", body, f"must be none, {', '.join(BODIES)}")
    latitude = cfg["gravity.latitude_deg"]
    if not -90.0 <= latitude <= 90.0:
        raise ConfigError("gravity.latitude_deg", latitude, "must be in [-90, 90] (deg; 90: the north pole)")
    if model == "uniform":
        if body != "none":
            raise ConfigError("gravity.body", body, "needs gravity.model = point_mass")
        return UniformGravity(g_m_s2=cfg["gravity.g_m_s2"])
    if model == "point_mass":
        keys = ("gravity.gm_m3_s2", "gravity.radius_m", "gravity.spin_period_s")
        if body == "none":
            gm, radius, period = (cfg[key] for key in keys)
        else:
            for key in keys:
                if cfg[key] != 0.0:
                    raise ConfigError(key, cfg[key], f"set by gravity.body = {body}; "
                                      "leave it 0, or use gravity.body = none")
            preset = BODIES[body]
            gm, radius, period = preset.gm_m3_s2, preset.radius_m, preset.spin_period_s
        return PointMassGravity.on_surface(gm, radius, period, latitude)
    raise ConfigError("gravity.model", model, "must be uniform or point_mass")


def brake_from_config(cfg: dict[str, Any], t_start_s: float = 0.0) -> BrakeCommand:
    return BrakeCommand(pair=cfg["brake.pair"], omega_f0_rad_s=cfg["brake.omega_f0_rad_s"],
                        beta_rad_s2=cfg["brake.beta_rad_s2"], t_c_s=cfg["brake.t_c_s"],
                        t_start_s=t_start_s)


def terrain_from_config(cfg: dict[str, Any]) -> FlatTerrain | RockTerrain:
    shapes = tuple(name.strip() for name in cfg["terrain.shapes"].split(","))
    return make_terrain(cfg["terrain.preset"], cfg["terrain.seed"], size_m=cfg["terrain.size_m"],
                        alpha=cfg["terrain.alpha"], embed_fraction=cfg["terrain.embed_fraction"],
                        d_min_m=cfg["terrain.d_min_m"], d_max_m=cfg["terrain.d_max_m"], shapes=shapes)


@dataclass(frozen=True)
class Scenario:
    """Everything a hop needs, built and validated from one configuration."""

    config: dict[str, Any]
    simulation: HopSimulation
    brake: BrakeCommand

    def resting_state(self, x_m: float, y_m: float, yaw_rad: float) -> NDArray[np.float64]:
        """The rover at rest on the ground at (x, y), turned by ``yaw`` about +z, sunk into the
        elastic layer by its static penetration m g / (c_l A) so the run starts in equilibrium
        (``g`` the vertical part of gravity less the centrifugal term of a spinning frame,
        ``ballistic.effective_acceleration``)."""
        sim = self.simulation
        q = quat_from_rotvec([0.0, 0.0, yaw_rad])
        vertices = sim.model.hull_vertices @ rotation_matrix(q).T
        y = np.zeros(STATE_SIZE)
        y[0:3] = (x_m, y_m, -vertices[:, 2].min())
        y[6:10] = q
        probe = 1e-9
        y[2] -= probe
        area = float(sim.terrain.elements(sim.placed_hull(y)).area.sum())
        g_down = -float(effective_acceleration(sim.gravity, y[0:3])[2])
        if area > 0.0 and g_down > 0.0:
            y[2] += probe - sim.model.mass_kg * g_down / (sim.contact.c_l * area)
        else:
            y[2] += probe
        return at_rest(y, sim.gravity)

    def rest_at(self, x_m: float, y_m: float, yaw_rad: float) -> NDArray[np.float64]:
        """The rover at rest at (x, y), turned by ``yaw`` (taken modulo a turn) about +z: resting
        on flat ground (``resting_state``), settled on a rock field (``placement.settled_state``).
        Raises ``ConfigError`` for a position the terrain cannot take, ``SimulationError`` if the
        rover finds no rest there."""
        yaw = math.remainder(yaw_rad, math.tau) if math.isfinite(yaw_rad) else yaw_rad
        if self.simulation.terrain.is_flat:
            if not all(math.isfinite(v) for v in (x_m, y_m, yaw)):
                raise ConfigError("start", [x_m, y_m, yaw_rad], "x, y and yaw must be finite")
            return self.resting_state(x_m, y_m, yaw)
        state = settled_state(self.simulation, x_m, y_m, yaw, rest=self.config["start.rest"])
        problem = rest_problem(self.simulation.terrain.elements(self.simulation.placed_hull(state)).depth)
        if problem is not None:
            raise SimulationError(problem)
        return state

    def free_state(self, x_m: float, y_m: float, z_m: float, yaw_rad: float) -> NDArray[np.float64]:
        """The rover level at (x, y, z), turned by ``yaw``, at rest in the frame, to fall from
        there. Raises ``ConfigError`` (key ``z``) for a ``z`` that is not finite, that puts the
        hull deeper into the terrain than the elastic layer (``contact.layer_thickness_m``), or so
        high that the fall would outlast ``hop.max_time_s``."""
        if not all(math.isfinite(v) for v in (x_m, y_m, z_m, yaw_rad)):
            raise ConfigError("position", [x_m, y_m, z_m, yaw_rad], "x, y, z and yaw must be finite")
        sim = self.simulation
        y = self.resting_state(x_m, y_m, math.remainder(yaw_rad, math.tau))
        y[2] = z_m
        gap, layer = sim.gap(y), sim.contact.layer_thickness_m
        if -gap > layer:
            raise ConfigError("z", z_m, f"puts the rover {-gap:.4g} m into the terrain, deeper than its elastic "
                              f"layer ({layer:g} m); place it higher, or let it settle")
        # The gap is exact near the terrain only; far above it, the height over the highest rock near.
        r = sim.hull_radius_m
        drop = max(gap, z_m - r - sim.terrain.top_height_near(x_m, y_m, r), 0.0)
        down = -float(effective_acceleration(sim.gravity, y[0:3])[2])
        if down > 0.0 and math.sqrt(2.0 * drop / down) > sim.hop.max_time_s:
            raise ConfigError("z", z_m, f"is {drop:.4g} m above the terrain: the fall would take "
                              f"{math.sqrt(2.0 * drop / down):.4g} s, longer than hop.max_time_s = {sim.hop.max_time_s:g} s")
        return y

    def start_state(self) -> NDArray[np.float64]:
        """The configured start (``start.placement``): ``settled``, resting on flat ground or
        settled at rest on the rocks; ``placed``, level and lowered to ``start.clearance_m``
        above the terrain (``placement.placed_state``), the brake starting before anything holds
        the rover."""
        cfg = self.config
        x, y, yaw = cfg["start.x_m"], cfg["start.y_m"], cfg["start.yaw_rad"]
        if cfg["start.placement"] == "placed":
            return placed_state(self.simulation, x, y, yaw, cfg["start.clearance_m"])
        return self.rest_at(x, y, yaw)

    def run(self, follow: str = "takeoff") -> HopResult:
        return self.simulation.run(self.start_state(), self.brake, t0=0.0, follow=follow)


def build(cfg: dict[str, Any]) -> Scenario:
    """Validate ``cfg`` (a ``config.load`` result) and build the scenario it describes."""
    model = rover_from_config(cfg)
    contact = contact_from_config(cfg)
    gravity = gravity_from_config(cfg)
    brake = brake_from_config(cfg)
    terrain = terrain_from_config(cfg)
    if cfg["integrator.max_step_s"] < 0:
        raise ConfigError("integrator.max_step_s", cfg["integrator.max_step_s"], "must be >= 0 (0: unlimited)")
    integrator = IntegratorSettings(
        method=cfg["integrator.method"], rtol=cfg["integrator.rtol"],
        atol_scale=cfg["integrator.atol_scale"], max_rhs_evaluations=cfg["integrator.max_rhs_evaluations"],
        max_step_s=cfg["integrator.max_step_s"] if cfg["integrator.max_step_s"] > 0 else math.inf)
    hop = HopSettings(max_time_s=cfg["hop.max_time_s"], settle_speed_m_s=cfg["hop.settle_speed_m_s"],
                      settle_time_s=cfg["hop.settle_time_s"])
    try:
        simulation = HopSimulation(model, contact, terrain, gravity, integrator, hop)
    except GeometryError as exc:  # a hull RoverModel accepted but the contact geometry cannot use
        raise ConfigError("rover.vertices_m", NO_VALUE, str(exc)) from None
    _check_start(cfg)
    _check_rest_possible(cfg, simulation)
    return Scenario(config=cfg, simulation=simulation, brake=brake)


def build_simulation(cfg: dict[str, Any]) -> HopSimulation:
    """The simulation of ``build(cfg)`` alone (what a worker process rebuilds from a configuration)."""
    return build(cfg).simulation


def _check_rest_possible(cfg: dict[str, Any], sim: HopSimulation) -> None:
    """The rover can rest at its start: wherever its hull reaches (one hull radius around the
    start), gravity less the centrifugal term of a spinning frame presses it down, and friction
    (``contact.friction_mu``) can hold what pulls it sideways. On a body that spins faster (or at
    a point of it where the spin wins), the rover would leave its start with no hop at all; the
    planner answers such a body itself (``PlanError``)."""
    gravity = sim.gravity
    if not np.any(gravity.spin_rad_s):
        return
    start = np.array([cfg["start.x_m"], cfg["start.y_m"], 0.0])
    reach = sim.hull_radius_m
    mu = sim.contact.friction_mu
    for offset in ((0, 0, 0), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0)):
        a = effective_acceleration(gravity, start + reach * np.array(offset, dtype=float))
        down, sideways = -float(a[2]), float(np.hypot(a[0], a[1]))
        if down > 0.0 and sideways <= mu * down:
            continue
        key = "gravity.latitude_deg" if cfg["gravity.body"] != "none" else "gravity.spin_period_s"
        why = (f"the centrifugal term exceeds gravity ({-down:.3g} m/s^2 up)" if not down > 0.0 else
               f"gravity less the centrifugal term pulls {sideways:.3g} m/s^2 sideways and only {down:.3g} m/s^2 "
               f"down, more than friction (mu = {mu:g}) holds")
        raise ConfigError(key, cfg[key], f"the body's spin throws the rover off its start: within {reach:.3g} m of "
                          f"it {why}; nothing rests there")


def _check_start(cfg: dict[str, Any]) -> None:
    placement, clearance = cfg["start.placement"], cfg["start.clearance_m"]
    if placement not in ("settled", "placed"):
        raise ConfigError("start.placement", placement, "must be settled or placed")
    if clearance < 0.0:
        raise ConfigError("start.clearance_m", clearance, "must be >= 0")
    if cfg["start.rest"] not in REST_TESTS:
        raise ConfigError("start.rest", cfg["start.rest"], f"must be one of {', '.join(REST_TESTS)}")
    if clearance > 0.0 and placement != "placed":
        raise ConfigError("start.clearance_m", clearance, "applies to start.placement = placed only")
