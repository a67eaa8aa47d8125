"""The simulator node: the hop core as a live ROS 2 simulator (SPEC §7; README, "The ROS 2 nodes",
has the topics, services, parameters and their semantics).

One thread owns the simulated world (the rover's state, simulation time, the motion being
integrated) and advances it one published instant at a time (``sim.live.LiveRun`` over a run
that a worker process integrates meanwhile, ``sim.remote``, or this process), so states,
contacts, TF, ``/clock`` and events go out while a hop is being computed, paced by
``real_time_factor`` (0: as fast as it computes). Services and actions hand their work to that
thread (``_call``), which interrupts an integration in progress to serve them.

Time advances while something moves (a hop, or the motion after a state was set) and the
simulation plays, or when it is stepped (``step_s`` per step; paused only). A rover at rest is
in equilibrium: time holds and ``/clock`` repeats it twice a second, so runs are deterministic
whatever the wall-clock pauses between commands.

Serves, under ``/simulator``, the simulation standard (``ros.standard``) and the hop layer on
top: ``place_rover`` (at rest at a point and yaw) and the ``execute_hop`` action (brake a wheel
pair, follow the hop to rest; a cancel stops the rover where it is). Configuration keys are
read-only parameters; the rates, ``real_time_factor`` and ``step_s`` can be set at run time.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import queue
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import rclpy
from hop_msgs.action import ExecuteHop
from hop_msgs.msg import ContactArray, RoverState, TakeoffEvent, TouchdownEvent
from hop_msgs.srv import PlaceRover
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import Result, SimulationState
from simulation_interfaces.srv import (GetEntities, GetEntityState, GetSimulationState, GetSimulatorFeatures,
                                       ResetSimulation, SetEntityState, SetSimulationState, StepSimulation)
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from hop_sim import scenario
from hop_sim.errors import ConfigError, SimulationError
from hop_sim.model.attitude import rotation_matrix
from hop_sim.model.flywheel import BrakeCommand
from hop_sim.ros import convert, live_view, names, parameters, standard, terrain_markers
from hop_sim.ros.standard import Refused, answer
from hop_sim.ros.node import reject_unknown_parameters, run_node
from hop_sim.sim.hop import Interrupted
from hop_sim.sim.live import LiveRun, SamplePlan
from hop_sim.sim.remote import RunWorker

COMMAND_TIMEOUT_S = 30.0
_NO_CONTACT = (np.zeros(0), np.zeros(3), np.zeros(3), np.zeros(0), np.zeros((0, 3)))
FEEDBACK_HZ = 20.0


@dataclass
class _Motion:
    """What the world is integrating: a hop (``goal`` is its ExecuteHop goal handle) or the
    free motion after a state was set or a hop was cancelled (``goal`` is ``None``)."""

    live: LiveRun
    brake: BrakeCommand | None
    goal: object | None = None
    hop_id: int = 0
    published: set[str] = field(default_factory=set)
    was_in_contact: bool = True
    feedback_phase: int = -1
    outcome: str | None = None          # "succeeded", "aborted", "canceled" once it ends
    message: str = ""
    finished: threading.Event = field(default_factory=threading.Event)


class SimulatorNode(Node):
    def __init__(self) -> None:
        super().__init__("simulator")
        self.cfg = parameters.declare_config(self)
        self.rates = parameters.declare_runtime(self, parameters.SIMULATOR_RUNTIME)
        use_worker, view_port = parameters.declare_processes(self)
        reject_unknown_parameters(self)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._build(use_worker)
        self._view = live_view.ViewProcess(view_port) if view_port else None

        # The world, owned by the world thread (read-only services read `_snapshot`).
        self.t = 0.0
        self.y = self.scenario.start_state()
        self.wheels: BrakeCommand | None = None
        self.state = SimulationState.STATE_PLAYING
        self.motion: _Motion | None = None
        self.hop_id = 0
        self._phase = RoverState.PHASE_RESTING
        self._snapshot = (self.t, self.y.copy(), self._phase)
        self._commands: queue.Queue = queue.Queue()
        self._wake = threading.Event()
        self.stopping = threading.Event()      # set by run_node at SIGINT / SIGTERM
        self._interruptible = True
        self._hop_reserved = threading.Lock()
        self._running = True
        self._pace: tuple[float, float] | None = None    # (wall, sim) the pacing counts from

        self.pub_clock = self.create_publisher(Clock, names.CLOCK, names.CLOCK_DEPTH)
        self.pub_state = self.create_publisher(RoverState, names.ROVER_STATE, names.STATE_QOS)
        self.pub_odom = self.create_publisher(Odometry, names.ROVER_ODOM, names.STREAM_DEPTH)
        self.pub_tf = self.create_publisher(TFMessage, names.TF, names.TF_DEPTH)
        self.pub_tf_static = self.create_publisher(TFMessage, names.TF_STATIC, names.TF_STATIC_QOS)
        self.pub_contacts = self.create_publisher(ContactArray, names.ROVER_CONTACTS, names.STREAM_DEPTH)
        self.pub_marker = self.create_publisher(Marker, names.ROVER_MARKER, names.STATE_QOS)
        self.pub_takeoff = self.create_publisher(TakeoffEvent, names.HOP_TAKEOFF, names.EVENT_QOS)
        self.pub_touchdown = self.create_publisher(TouchdownEvent, names.HOP_TOUCHDOWN, names.EVENT_QOS)
        self.pub_terrain = self.create_publisher(MarkerArray, names.TERRAIN_MARKERS, names.EVENT_QOS)

        group = ReentrantCallbackGroup()
        services = (
            (PlaceRover, names.PLACE_ROVER, self._place),
            (ResetSimulation, names.RESET_SIMULATION, self._reset),
            (GetSimulationState, names.GET_SIMULATION_STATE, lambda _rq, rs: standard.simulation_state(rs, self.state)),
            (SetSimulationState, names.SET_SIMULATION_STATE, self._set_simulation_state),
            (StepSimulation, names.STEP_SIMULATION, self._step_simulation),
            (GetEntities, names.GET_ENTITIES, lambda request, response: standard.list_entities(request.filters, response)),
            (GetEntityState, names.GET_ENTITY_STATE, self._get_entity_state),
            (SetEntityState, names.SET_ENTITY_STATE, self._set_entity_state),
            (GetSimulatorFeatures, names.GET_SIMULATOR_FEATURES,
             lambda _rq, rs: standard.simulator_features(rs, self.rates["step_s"], names.EXECUTE_HOP)),
        )
        for kind, name, callback in services:
            self.create_service(kind, name, callback, callback_group=group)
        self._hop_action = ActionServer(
            self, ExecuteHop, names.EXECUTE_HOP, execute_callback=self._execute_hop,
            goal_callback=self._accept_hop, cancel_callback=self._cancel_hop, callback_group=group)
        self._steps_action = ActionServer(
            self, SimulateSteps, names.SIMULATE_STEPS, execute_callback=self._simulate_steps,
            goal_callback=lambda _goal: GoalResponse.ACCEPT, cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=group)

        self._feedback_wall = 0.0
        self._ground = terrain_markers.GroundCover.publish(self.pub_terrain, self.simulation.terrain, self.y)
        self.pub_marker.publish(convert.hull_marker(self.simulation.hull))
        self.pub_tf_static.publish(convert.static_transforms(self.simulation.model.com_offset_m))
        self._emit(self.t, self.y, RoverState.PHASE_RESTING)
        self._thread = threading.Thread(target=self._world_loop, name="world", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"simulator ready: terrain {self.cfg['terrain.preset']}, mu {self.cfg['contact.friction_mu']}, "
            f"rover at ({self.y[0]:.3f}, {self.y[1]:.3f}, {self.y[2]:.4f}) m")

    def _build(self, use_worker: bool) -> None:
        """The scenario, and the worker process that integrates runs while this one publishes
        (building its simulation meanwhile); without it runs are integrated here, in turns."""
        worker = RunWorker(functools.partial(scenario.build_simulation, self.cfg)) if use_worker else None
        try:
            self.scenario = scenario.build(self.cfg)
        except BaseException:
            if worker is not None:
                worker.close()
            raise
        self.simulation = self.scenario.simulation
        self._worker = worker
        try:
            if worker is not None:
                worker.ready()
        except SimulationError as exc:
            self.get_logger().warning(f"{exc}: integrating in this process")
            self._worker = None

    def destroy_node(self) -> None:
        thread = getattr(self, "_thread", None)   # absent when the constructor refused its parameters
        if thread is not None:
            self._running = False
            self._wake.set()
            thread.join(timeout=5.0)
        for child in (getattr(self, "_worker", None), getattr(self, "_view", None)):
            if child is not None:
                child.close()
        super().destroy_node()

    # --- parameters -----------------------------------------------------------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        """Run-time changes: the rates, the pace and the step take effect at once (the pace
        counts anew from the present); everything else is read-only (its descriptor says so,
        and rclpy refuses it with that reason before this is called)."""
        updates = {}
        for p in params:
            if p.name not in parameters.SIMULATOR_RUNTIME:
                continue
            try:
                updates[p.name] = parameters.check_runtime(parameters.SIMULATOR_RUNTIME, p.name, p.value)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if updates:
            self.rates = {**self.rates, **updates}
            self._pace = None
            self._wake.set()
        return SetParametersResult(successful=True)

    def _plan(self) -> SamplePlan:
        return SamplePlan(self.rates["state_rate_hz"], self.rates["flight_state_rate_hz"])

    # --- publishing -----------------------------------------------------------------------
    def _emit(self, t: float, y: np.ndarray, phase: int, contacts=None, gap: float | None = None,
              feedback: object | None = None) -> RoverState:
        """Publish the world at ``t``: /clock, state, odometry, TF, and the contacts when in
        contact or just out of it (``contacts``: the motion, which remembers whether the previous
        instant was in contact); ``gap``, the terrain gap at ``y`` when the caller has it;
        ``feedback``, the hop's goal handle when its feedback is due. The state is what the
        world is from now on (``_snapshot``). Returns the RoverState."""
        if gap is None:
            gap = self.simulation.gap(y)
        y = y.copy()
        self._phase = phase
        self._snapshot = (t, y, phase)
        wheels = self.wheels.relative_speeds(t) if self.wheels is not None else np.zeros(6)
        elements, force, moment, fn, ft = self.simulation.contact_state(y, outlined=True) if gap < 0.0 else _NO_CONTACT
        self.pub_clock.publish(Clock(clock=convert.stamp(t)))
        state = convert.rover_state(t, y, wheels, len(elements), phase, self.simulation.gravity.spin_rad_s)
        self.pub_state.publish(state)
        self.pub_odom.publish(convert.odometry(state))
        self.pub_tf.publish(TFMessage(transforms=[convert.body_transform(state)]))
        self._ground.follow(y[0], y[1])
        if contacts is not None and (len(elements) > 0 or contacts.was_in_contact):
            self.pub_contacts.publish(convert.contact_array(t, elements, force, moment, fn, ft))
        if contacts is not None:
            contacts.was_in_contact = len(elements) > 0
        if feedback is not None:
            feedback.publish_feedback(ExecuteHop.Feedback(
                phase=phase, sim_time=float(t), position=state.pose.position,
                speed=float(np.linalg.norm(y[3:6])), contact_element_count=state.contact_element_count))
        return state

    def _hop_phase(self, motion: _Motion, t: float, in_contact: bool) -> int:
        """RoverState.PHASE_* at ``t`` of a motion, as the whole run defines it."""
        run = motion.live.run
        if motion.goal is None:
            if run.done and t >= run.t:
                return RoverState.PHASE_RESTING
            return RoverState.PHASE_CONTACT if in_contact else RoverState.PHASE_FLIGHT
        brake = motion.brake
        takeoff_t = run.t_brake + run.takeoff.time_s if run.takeoff is not None else math.inf
        if run.done and run.result().settled is not None and t >= run.t_brake + run.result().settled.time_s:
            return RoverState.PHASE_SETTLED
        if t < takeoff_t and t < brake.t_end_s:
            return RoverState.PHASE_BRAKING
        return RoverState.PHASE_CONTACT if in_contact else RoverState.PHASE_FLIGHT

    @staticmethod
    def _event_message(motion: _Motion, name: str):
        """The hop's event ``name`` ("takeoff", "touchdown", "settled") as its message, or
        ``None`` while the run has not reached it."""
        run = motion.live.run
        if name == "takeoff":
            return convert.takeoff_event(motion.hop_id, motion.brake, run.takeoff) if run.takeoff else None
        if name == "touchdown":
            return None if run.touchdown is None else convert.touchdown_event(
                motion.hop_id, TouchdownEvent.KIND_TOUCHDOWN, motion.brake, run.touchdown, run.takeoff, 1)
        result = run.result() if run.done else None
        return None if result is None or result.settled is None else convert.touchdown_event(
            motion.hop_id, TouchdownEvent.KIND_SETTLED, motion.brake, result.settled, result.takeoff, result.bounces)

    def _publish_events(self, motion: _Motion, t: float, every: bool = False) -> None:
        if motion.goal is None:
            return
        for name, _when in motion.live.events_until(math.inf if every else t):
            if name not in motion.published:
                motion.published.add(name)
                (self.pub_takeoff if name == "takeoff" else self.pub_touchdown).publish(self._event_message(motion, name))

    def _emit_motion(self, motion: _Motion, t: float) -> None:
        """Hand out instant ``t`` of the motion and publish it, its events and the hop's
        feedback: at every phase change, else at most FEEDBACK_HZ per wall second (every state
        is on /rover/state)."""
        y = motion.live.take(t)
        gap = self.simulation.gap(y)
        phase = self._hop_phase(motion, t, gap < 0.0)
        now = time.monotonic()
        due = motion.goal is not None and (phase != motion.feedback_phase or motion.live.done
                                           or now - self._feedback_wall >= 1.0 / FEEDBACK_HZ)
        if due:
            motion.feedback_phase, self._feedback_wall = phase, now
        self._emit(t, y, phase, contacts=motion, gap=gap, feedback=motion.goal if due else None)
        self.t, self.y = t, y
        self._publish_events(motion, t)

    # --- the world thread -------------------------------------------------------------
    def _interrupted(self) -> bool:
        return self._interruptible and self._wake.is_set()

    def _world_loop(self) -> None:
        idle_since = time.monotonic()
        while self._running:
            self._wake.clear()
            self._drain()
            motion = self.motion
            if motion is not None and motion.goal is not None and motion.goal.is_cancel_requested:
                self._cancel_motion(motion)
                continue
            if motion is not None and self.state == SimulationState.STATE_PLAYING:
                try:
                    self._play(motion)
                except Interrupted:
                    pass
                except Exception as exc:   # the motion ends with the reason; the world goes on serving
                    reason = f"the simulation failed at t = {self.t:.9f} s: {str(exc).splitlines()[0]}"
                    self.get_logger().error(reason)
                    self._stop_motion("aborted", reason)
                idle_since = time.monotonic()
                continue
            self._pace = None
            left = 0.5 - (time.monotonic() - idle_since)
            if left <= 0 or not self._wake.wait(timeout=left):
                self.pub_clock.publish(Clock(clock=convert.stamp(self.t)))
                idle_since = time.monotonic()

    def _drain(self) -> None:
        while True:
            try:
                work, reply = self._commands.get_nowait()
            except queue.Empty:
                return
            self._interruptible = False
            try:
                reply["value"] = work()
            except Refused as exc:
                reply["refused"] = exc
            except Exception as exc:   # a failure inside a command is the caller's to report
                reply["error"] = exc
            finally:
                self._interruptible = True
                reply["done"].set()

    def _call(self, work: Callable[[], object]):
        """Run ``work`` on the world thread and return its value (``Refused`` re-raised)."""
        reply = {"done": threading.Event()}
        self._commands.put((work, reply))
        self._wake.set()
        if not reply["done"].wait(timeout=COMMAND_TIMEOUT_S):
            raise Refused(Result.RESULT_OPERATION_FAILED, f"the simulation did not answer within {COMMAND_TIMEOUT_S:g} s")
        if "refused" in reply:
            raise reply["refused"]
        if "error" in reply:
            raise Refused(Result.RESULT_OPERATION_FAILED, str(reply["error"]).splitlines()[0])
        return reply.get("value")

    def _play(self, motion: _Motion) -> None:
        """Publish the motion's next instant, paced by ``real_time_factor``."""
        t = motion.live.next_time()
        if t is None:
            self._end_motion(motion)
            return
        rtf = self.rates["real_time_factor"]
        if rtf > 0:
            if self._pace is None:
                self._pace = (time.monotonic(), motion.live.cursor)
            wall0, sim0 = self._pace
            delay = wall0 + (t - sim0) / rtf - time.monotonic()
            if delay > 0 and self._wake.wait(timeout=delay):
                return
        self._emit_motion(motion, t)
        if motion.live.done:
            self._end_motion(motion)

    def _end_motion(self, motion: _Motion, publish: bool = True) -> None:
        """The motion's run is over (its last instant handed out): the world holds its last
        state; a free motion's end is published as the rover at rest."""
        run = motion.live.run
        result = run.result()
        self._publish_events(motion, run.t, every=True)
        self.t, self.y = run.t, result.final_state.copy()
        if motion.brake is not None:
            self.wheels = motion.brake.held(run.t)
        self._phase = RoverState.PHASE_SETTLED if motion.goal is not None and result.settled else RoverState.PHASE_RESTING
        if publish and motion.goal is None:
            self._emit(self.t, self.y, RoverState.PHASE_RESTING)
        self._finish(motion, "succeeded" if result.ok else "aborted", "" if result.ok else result.error)

    def _finish(self, motion: _Motion, outcome: str, message: str) -> None:
        close = getattr(motion.live.run, "close", None)
        if close is not None:
            close()   # a run the worker integrates stops there too
        motion.outcome, motion.message = outcome, message
        if self.motion is motion:
            self.motion = None
        motion.finished.set()

    def _stop_motion(self, outcome: str, message: str) -> None:
        """End the motion at the instant last published (the world's time and state)."""
        motion = self.motion
        if motion is None:
            return
        if motion.brake is not None:
            self.wheels = motion.brake.held(self.t)
        self._finish(motion, outcome, message)

    def _cancel_motion(self, motion: _Motion) -> None:
        """A cancelled hop stops the rover where it is: at the last published instant, its
        velocity relative to the terrain set to zero; it then settles from there."""
        self._stop_motion("canceled", f"cancelled at t = {self.t:.9f} s")
        y = self.y.copy()
        y[3:6] = 0.0
        y[10:13] = rotation_matrix(y[6:10]).T @ self.simulation.gravity.spin_rad_s
        self._start_free(y)

    def _start_run(self, y: np.ndarray, brake: BrakeCommand | None, follow: str, max_time_s: float | None = None):
        """A run from ``y`` at the present: integrated by the worker process while this one
        publishes (``sim.remote``), or here when there is no worker."""
        if self._worker is not None and self._worker.alive():
            return self._worker.start(y, brake, self.t, follow, self.simulation.gap(y) < 0.0, max_time_s,
                                      self._interrupted)
        simulation = self.simulation if max_time_s is None else self.simulation.with_max_time(max_time_s)
        return simulation.start(y, brake, self.t, follow, self._interrupted)

    def _start_free(self, y: np.ndarray) -> RoverState:
        """The rover's own motion from state ``y`` at the present, until it is at rest."""
        run = self._start_run(y, self.wheels, "settle")
        self.motion = _Motion(LiveRun(run, self._plan()), self.wheels)
        self.y = y
        self._pace = None
        return self._emit(self.t, y, RoverState.PHASE_CONTACT if self.simulation.gap(y) < 0
                          else RoverState.PHASE_FLIGHT, contacts=self.motion)

    def _step(self, steps: int) -> None:
        """Advance ``steps`` steps of ``step_s`` (on the world thread); each publishes the world
        at its end (instants the publication plan has inside a step are not published)."""
        dt = self.rates["step_s"]
        t_start = self.t
        for k in range(1, steps + 1):
            t = t_start + k * dt
            motion = self.motion
            if motion is not None:
                motion.live.decide(t)
                run = motion.live.run
                if not (run.done and t >= run.t):
                    self._emit_motion(motion, t)
                    continue
                # The motion ends within this step: it rests from its last instant on.
                if motion.live.cursor < run.t:
                    motion.live.take(run.t)
                self._end_motion(motion, publish=False)
            self.t = t
            self._emit(t, self.y, self._phase)

    # --- the hop layer ----------------------------------------------------------------
    def _accept_hop(self, _goal) -> GoalResponse:
        return GoalResponse.ACCEPT if self._hop_reserved.acquire(blocking=False) else GoalResponse.REJECT

    def _cancel_hop(self, _goal) -> CancelResponse:
        self._wake.set()
        return CancelResponse.ACCEPT

    def _execute_hop(self, goal_handle):
        response = ExecuteHop.Result()
        try:
            goal = goal_handle.request
            try:
                motion = self._call(lambda: self._start_hop(goal_handle, goal))
            except Refused as exc:
                goal_handle.abort()
                response.message = str(exc)
                return response
            while not motion.finished.wait(timeout=0.5):
                if not rclpy.ok() or self.stopping.is_set():
                    response.message = "the simulator is shutting down"
                    break
            for name in ("takeoff", "touchdown", "settled"):
                message = self._event_message(motion, name)
                if message is not None:
                    setattr(response, name, message)
            response.success = motion.outcome == "succeeded"
            response.message = motion.message or response.message
            if motion.outcome == "succeeded":
                goal_handle.succeed()
            elif motion.outcome == "canceled":
                goal_handle.canceled()
            else:
                goal_handle.abort()
            return response
        finally:
            self._hop_reserved.release()

    def _start_hop(self, goal_handle, goal) -> _Motion:
        try:
            brake = convert.brake_command(goal.command, t_start_s=self.t)
        except ValueError as exc:
            raise Refused(Result.RESULT_OPERATION_FAILED, str(exc).splitlines()[0]) from None
        max_time = goal.max_sim_time
        if not math.isfinite(max_time):
            raise Refused(Result.RESULT_OPERATION_FAILED, f"max_sim_time = {max_time!r}: must be finite")
        # A motion in progress (settling after a state was set) ends here; the hop starts from it.
        self._stop_motion("aborted", "superseded by a hop")
        self.hop_id += 1
        self.wheels = brake
        run = self._start_run(self.y, brake, "rest", max_time if max_time > 0 else None)
        motion = _Motion(LiveRun(run, self._plan()), brake, goal=goal_handle, hop_id=self.hop_id)
        self.motion = motion
        self._pace = None
        self._emit_motion(motion, self.t)
        self.get_logger().info(f"hop {self.hop_id}: wheel pair {goal.command.wheel_pair} braked at "
                               f"beta = {goal.command.beta:g} rad/s^2 from t = {self.t:.3f} s")
        return motion

    def _place(self, request: PlaceRover.Request, response: PlaceRover.Response) -> PlaceRover.Response:
        def place():
            if self._hop_running():
                raise Refused(Result.RESULT_INCORRECT_STATE, "a hop is running")
            if request.reset:
                y = self.scenario.start_state()
            else:
                p = request.position
                try:
                    y = (self.scenario.rest_at(p.x, p.y, request.yaw) if request.settle
                         else self.scenario.free_state(p.x, p.y, p.z, request.yaw))
                except (ValueError, SimulationError) as exc:
                    raise Refused(Result.RESULT_OPERATION_FAILED, str(exc).splitlines()[0]) from None
            self._stop_motion("aborted", "the rover was placed")
            self.wheels = None
            self.y = y
            if request.reset or request.settle:
                return self._emit(self.t, y, RoverState.PHASE_RESTING)
            return self._start_free(y)

        try:
            response.state = self._call(place)
            response.success = True
        except Refused as exc:
            response.success, response.message = False, str(exc)
        return response

    # --- simulation_interfaces: simulation state ------------------------------------
    def _hop_running(self) -> bool:
        return self.motion is not None and self.motion.goal is not None

    def _reset(self, request, response):
        scope = request.scope
        known = (ResetSimulation.Request.SCOPE_DEFAULT, ResetSimulation.Request.SCOPE_ALL)
        parts = ResetSimulation.Request.SCOPE_TIME | ResetSimulation.Request.SCOPE_STATE | ResetSimulation.Request.SCOPE_SPAWNED

        def reset():
            if scope not in known and scope & ~parts:
                raise Refused(Result.RESULT_FEATURE_UNSUPPORTED, f"scope {scope}: not a combination of SCOPE_TIME, "
                               "SCOPE_STATE and SCOPE_SPAWNED")
            if self._hop_running():
                raise Refused(Result.RESULT_INCORRECT_STATE,
                               f"a hop is running (hop {self.motion.hop_id}): cancel it before resetting")
            self._reset_world(time_too=scope in known or bool(scope & ResetSimulation.Request.SCOPE_TIME),
                              state_too=scope in known or bool(scope & ResetSimulation.Request.SCOPE_STATE))

        return answer(response, lambda: self._call(reset))

    def _reset_world(self, time_too: bool, state_too: bool) -> None:
        """Back to time 0 and/or the configured start state, at rest, nothing moving. (Nothing
        is ever spawned, so SCOPE_SPAWNED has nothing to remove.)"""
        moving = self.motion is not None and not state_too
        t_before = self.t
        self._stop_motion("aborted", "the simulation was reset")
        if state_too:
            self.y = self.scenario.start_state()
            self.wheels = None
        if time_too:
            self.t = 0.0
            if self.wheels is not None:
                # The wheels keep their speeds; their law restarts with the clock.
                self.wheels = dataclasses.replace(self.wheels.held(t_before), t_start_s=0.0)
        self._pace = None
        if moving:
            # Only the time was reset: the rover's own motion goes on from its state.
            self._start_free(self.y)
        else:
            self._emit(self.t, self.y, RoverState.PHASE_RESTING)

    def _set_simulation_state(self, request, response):
        target = request.state.state
        states = {SimulationState.STATE_STOPPED: "stopped", SimulationState.STATE_PLAYING: "playing",
                  SimulationState.STATE_PAUSED: "paused", SimulationState.STATE_QUITTING: "quitting"}

        def change():
            if target not in states:
                raise Refused(Result.RESULT_OPERATION_FAILED, f"unknown simulation state {target}")
            if target == self.state:
                raise Refused(SetSimulationState.Response.ALREADY_IN_TARGET_STATE,
                               f"the simulation is already {states[target]}")
            if target == SimulationState.STATE_STOPPED:
                if self._hop_running():
                    raise Refused(SetSimulationState.Response.STATE_TRANSITION_ERROR,
                                   f"a hop is running (hop {self.motion.hop_id}): cancel it before stopping")
                self._reset_world(time_too=True, state_too=True)
            self.state = target
            self._pace = None
            if target == SimulationState.STATE_QUITTING:
                self.get_logger().info("quitting (SetSimulationState STATE_QUITTING)")
                threading.Timer(0.2, rclpy.try_shutdown).start()

        return answer(response, lambda: self._call(change))

    def _step_simulation(self, request, response):
        def step():
            self._check_steps(request.steps)
            self._step(int(request.steps))

        return answer(response, lambda: self._call(step))

    def _check_steps(self, steps: int) -> None:
        if self.state == SimulationState.STATE_PLAYING:
            raise Refused(Result.RESULT_INCORRECT_STATE, "the simulation is playing: pause it before stepping")
        if self.state == SimulationState.STATE_QUITTING:
            raise Refused(Result.RESULT_INCORRECT_STATE, "the simulation is quitting")
        if steps < 1:
            raise Refused(Result.RESULT_OPERATION_FAILED, f"steps = {steps}: must be >= 1")

    def _simulate_steps(self, goal_handle):
        steps = int(goal_handle.request.steps)
        result = SimulateSteps.Result()
        try:
            self._call(lambda: self._check_steps(steps))
        except Refused as exc:
            result.result.result, result.result.error_message = exc.code, str(exc)
            goal_handle.abort()
            return result
        done = 0
        while done < steps:
            if goal_handle.is_cancel_requested:
                result.result.result = Result.RESULT_OK
                result.result.error_message = f"cancelled after {done} of {steps} steps"
                goal_handle.canceled()
                return result
            try:
                # One step per call, so other requests (and a cancel) are served between steps.
                self._call(lambda: (self._check_steps(1), self._step(1)))
            except Refused as exc:
                result.result.result, result.result.error_message = exc.code, str(exc)
                goal_handle.abort()
                return result
            done += 1
            goal_handle.publish_feedback(SimulateSteps.Feedback(completed_steps=done, remaining_steps=steps - done))
        result.result.result = Result.RESULT_OK
        goal_handle.succeed()
        return result

    # --- simulation_interfaces: entities ---------------------------------------------
    def _get_entity_state(self, request, response):
        t, y, _phase = self._snapshot
        if request.entity == standard.ROVER:
            dy = self.simulation.derivative(t, y, self.wheels)
            response.state = standard.rover_state(t, y, dy, self.simulation.gravity.spin_rad_s)
        elif request.entity == standard.TERRAIN:
            response.state = standard.terrain_state(t)
        else:
            response.result.result = Result.RESULT_NOT_FOUND
            response.result.error_message = standard.unknown_entity(request.entity)
            return response
        response.result.result = Result.RESULT_OK
        return response

    def _set_entity_state(self, request, response):
        entity, state = request.entity, request.state

        def set_state():
            if entity == standard.TERRAIN:
                raise Refused(Result.RESULT_OPERATION_FAILED, "the terrain is static: its state cannot be set")
            if entity != standard.ROVER:
                raise Refused(Result.RESULT_NOT_FOUND, standard.unknown_entity(entity))
            y = standard.state_vector(state, self.simulation.gravity.spin_rad_s)
            depth = -self.simulation.gap(y)
            layer = self.simulation.contact.layer_thickness_m
            if depth > layer:
                raise Refused(SetEntityState.Response.INVALID_POSE,
                               f"that pose puts the rover {depth:.4g} m into the terrain, deeper than its "
                               f"elastic layer ({layer:g} m)")
            if self._hop_running():
                self._stop_motion("aborted", f"the rover's state was set at t = {self.t:.9f} s (SetEntityState)")
            else:
                self._stop_motion("aborted", "the rover's state was set")
            self._start_free(y)

        return answer(response, lambda: self._call(set_state))


def main(args: list[str] | None = None) -> int:
    return run_node(SimulatorNode, "simulator", args)


if __name__ == "__main__":
    sys.exit(main())
