"""`hop demo`: the whole stack in one command (issue 5, SPEC §7).

Starts the simulator, the controller and the recorder as separate processes (the
colcon-installed executables, found through the ament index), waits until the recorder is
subscribed to the project's topics, calls ``/plan_hop`` for the target with ``execute`` (trial
hop, calibration, real hop), prints target against achieved distance, k and beta, stops the
recorder with SIGINT (a complete MCAP file), ends the nodes, then summarises the recording and
replays it briefly at a high rate factor. Every process it starts, it ends.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import signal
import subprocess
import threading
import time

from hop_sim.bag.reader import format_summary, summarize
from hop_sim.errors import HopError
from hop_sim.ros import names
from hop_sim.ros.env import default_to_localhost
from hop_sim.ros.replayer import replay

READY = {"simulator": "simulator ready", "controller": "controller ready"}
#: The speed factor the demo replays its recording at.
REPLAY_RATE = 1000.0


class DemoError(HopError):
    """The demo could not run: a node refused its parameters (``exit_code`` 2, bad input) or
    failed (1). The message is one line."""

    def __init__(self, message: str, exit_code: int = 1) -> None:
        super().__init__(message)
        self.exit_code = exit_code
RECORDED_BEFORE_START = (names.ROVER_STATE, names.HOP_TAKEOFF, names.HOP_TOUCHDOWN, names.CLOCK)


def _executable(package: str, name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(pathlib.Path(get_package_prefix(package)) / "lib" / package / name)


class _Process:
    """A child process whose stderr is read in the background for readiness lines."""

    def __init__(self, name: str, args: list[str], log_dir: pathlib.Path) -> None:
        self.name = name
        self.log_path = log_dir / f"{name}.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.PIPE, text=True,
                                     start_new_session=True)
        self.lines: list[str] = []
        self._changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self._log.write(line)
            self._log.flush()
            with self._changed:
                self.lines.append(line)
                self._changed.notify_all()

    def wait_for(self, words: tuple[str, ...], timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while not all(any(w in line for line in self.lines) for w in words):
                left = deadline - time.monotonic()
                code = self.proc.poll()
                if code is not None:
                    said = next((line.strip() for line in reversed(self.lines) if line.strip()), "")
                    raise DemoError(f"{self.name} exited with code {code}: {said or 'no message'} "
                                    f"(log {self.log_path})", 2 if code == 2 else 1)
                if left <= 0:
                    raise DemoError(f"{self.name} not ready within {timeout_s:g} s (log {self.log_path})")
                self._changed.wait(timeout=min(left, 0.2))

    def stop(self, timeout_s: float = 10.0) -> int | None:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                continue
        self._reader.join(timeout=2.0)
        self._log.close()
        return self.proc.returncode


def _plan_hop(target_m: float, heading_rad: float, timeout_s: float) -> dict:
    import rclpy
    from hop_msgs.srv import PlanHop
    from rclpy.node import Node

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = Node("hop_demo", context=context)
        client = node.create_client(PlanHop, names.PLAN_HOP)
        if not client.wait_for_service(timeout_sec=20.0):
            raise DemoError(f"{names.PLAN_HOP} not available within 20 s")
        future = client.call_async(PlanHop.Request(target_distance=target_m, heading=heading_rad, execute=True))
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        response = future.result()
        if response is None:
            raise DemoError(f"no {names.PLAN_HOP} response within {timeout_s:g} s")
        return {"success": response.success, "reason": response.reason, "k_m_s": response.k,
                "beta_rad_s2": response.beta, "predicted_v_h_m_s": response.predicted_v_h,
                "predicted_theta_h_deg": math.degrees(response.predicted_theta_h),
                "predicted_flight_time_s": response.predicted_flight_time,
                "trial_hop_performed": response.trial_hop_performed,
                "achieved_distance_m": response.achieved_distance}
    finally:
        rclpy.try_shutdown(context=context)


def new_recording_path(out_dir: pathlib.Path) -> pathlib.Path:
    """``demo.mcap`` in ``out_dir``, or, when earlier demos are there, the first free
    ``demo-N.mcap`` (N = 2, 3, ...): an earlier recording is never overwritten."""
    path, n = out_dir / "demo.mcap", 1
    while path.exists() or path.is_symlink():
        n += 1
        path = out_dir / f"demo-{n}.mcap"
    return path


def run(out_dir: pathlib.Path, target_m: float, heading_rad: float, as_json: bool,
        sim_args: list[str], controller_args: list[str], replay_s: float) -> int:
    default_to_localhost()
    out_dir.mkdir(parents=True, exist_ok=True)
    recording = new_recording_path(out_dir)
    say = (lambda *a: None) if as_json else (lambda *a: print(*a, flush=True))
    if recording.name != "demo.mcap":
        say(f"demo: {out_dir / 'demo.mcap'} exists and is kept; recording to {recording}")
    started = time.monotonic()
    recorder = _Process("recorder", [_executable("hop_sim", "recorder"), "--out", str(recording)], out_dir)
    nodes = []
    summary: dict = {"target_m": target_m, "recording": str(recording)}
    try:
        nodes.append(_Process("simulator", [_executable("hop_sim", "simulator"), *sim_args], out_dir))
        nodes.append(_Process("controller", [_executable("hop_control", "controller"), *controller_args], out_dir))
        for node in nodes:
            node.wait_for((READY[node.name],), 30.0)
        recorder.wait_for(tuple(f"recording {topic} " for topic in RECORDED_BEFORE_START), 30.0)
        say(f"demo: simulator, controller and recorder up ({time.monotonic() - started:.1f} s); "
            f"calling {names.PLAN_HOP} for {target_m:g} m")
        summary.update(_plan_hop(target_m, heading_rad, timeout_s=300.0))
        # The reply can overtake the last messages of the hop on their way to the recorder.
        time.sleep(1.0)
    finally:
        recorder.stop()
        for node in nodes:
            node.stop()
    summary["plan_wall_s"] = time.monotonic() - started
    if summary.get("success"):
        error = summary["achieved_distance_m"] - target_m
        summary["error_m"] = error
        say(f"target {target_m:.3f} m, achieved {summary['achieved_distance_m']:.3f} m "
            f"(error {error:+.3f} m, {100 * error / target_m:+.1f}%)")
        say(f"k = {summary['k_m_s']:.4e} m s from the trial hop, beta = {summary['beta_rad_s2']:.3f} rad/s^2, "
            f"predicted v_h = {summary['predicted_v_h_m_s']:.5f} m/s at {summary['predicted_theta_h_deg']:.2f} deg")
    else:
        say(f"demo: {names.PLAN_HOP} failed: {summary.get('reason')}")
    say(f"recording: {recording}")

    rec = summarize(recording)
    summary["recording_messages"] = rec.message_count
    summary["recording_closed_cleanly"] = rec.closed_cleanly
    summary["recorded_takeoffs"] = len(rec.takeoffs)
    if not as_json:
        print(format_summary(rec), flush=True)
    # The replay is paced at 1000x: it is given its paced span and replay_s more for publishing.
    limit_s = replay_s + rec.duration_s / REPLAY_RATE
    stop = threading.Event()
    timer = threading.Timer(limit_s, stop.set)
    timer.start()
    try:
        result = replay(recording, rate=REPLAY_RATE, wait_s=0.0, stop=stop, summary=rec)
        summary["replayed_messages"] = sum(result.published.values())
    finally:
        timer.cancel()
    say(f"replayed {summary['replayed_messages']} messages at {REPLAY_RATE:g}x for up to {limit_s:.1f} s "
        f"(hop replay {recording} replays it at recorded speed)")
    summary["wall_s"] = time.monotonic() - started
    if as_json:
        print(json.dumps(summary))
    else:
        print(f"demo: done in {summary['wall_s']:.1f} s", flush=True)
    return 0 if summary.get("success") else 1
