"""The rest ensemble on worker processes (``control.pool.MemberPool``): the same predictions as
the members run one after the other here, and a worker that dies is one line, not a hang."""

import os
import signal
import subprocess
import sys
import time

import pytest

from hop_sim import config, scenario
from hop_sim.control import strategy
from hop_sim.control.planner import PlanError
from hop_sim.control.pool import MemberPool
from hop_sim.control.settings import Settings

UNCERTAINTY = strategy.RestUncertainty(members=4, seed=1)


def _rested(overrides: list[str]):
    built = scenario.build(config.load(None, overrides))
    state = built.start_state()
    settings = Settings()
    pair, sign, _ = strategy.direction(0.0, state)
    calibration, _ = strategy.trial(built.simulation, state, pair, sign, settings)
    return built, state, pair, sign, settings, calibration


@pytest.fixture(scope="module")
def rested():
    return _rested([])


@pytest.mark.parametrize("overrides, uncertainty, betas", [
    ([], UNCERTAINTY, (30.0, 60.0)),
    # The node's 12 members at a beta where, before the hull topology was made independent of the
    # pose it is first found at, 6 of the 12 rests differed between the pool and here.
    (["terrain.preset=rocks_11_12cm", "contact.friction_mu=0.75"], strategy.RestUncertainty(), (25.0,)),
], ids=["flat", "rocks_11_12cm"])
def test_the_pool_predicts_the_rest_the_members_give_here_to_the_bit(overrides, uncertainty, betas):
    # On rocks the workers' terrains meet the rover at other poses first than this one's: the
    # same gaps all the same (rockpack.HullTopology), so the same bounces to the same rest.
    built, state, pair, sign, settings, calibration = _rested(overrides)
    here = strategy.rest_predictor(built.simulation, state, pair, sign, settings, calibration, uncertainty)
    pool = MemberPool(built.config, 2)
    try:
        there = strategy.rest_predictor(built.simulation, state, pair, sign, settings, calibration, uncertainty,
                                        pool=pool)
        for beta in betas:
            a, b = here(beta), there(beta)
            assert len(a.rest_m) >= 2 and a.unsettled + len(a.rest_m) == uncertainty.members
            assert a == b
    finally:
        pool.close()


def test_a_worker_that_dies_is_a_plan_error_and_the_next_call_starts_new_ones(rested):
    built, state, pair, sign, settings, calibration = rested
    pool = MemberPool(built.config, 2)
    try:
        jobs = [(strategy.TrialStart(state, pair, sign), 20.0, settings)] * UNCERTAINTY.members
        first = pool.map(UNCERTAINTY, strategy.member_k, jobs)
        victim = next(iter(pool._executor._processes))
        os.kill(victim, signal.SIGKILL)
        deadline = time.monotonic() + 30.0   # until the executor has seen it die
        while not pool._executor._broken and time.monotonic() < deadline:
            time.sleep(0.05)
        with pytest.raises(PlanError, match=r"^a worker of the rest ensemble died \(killed, out of memory"):
            pool.map(UNCERTAINTY, strategy.member_k, jobs)
        assert pool.map(UNCERTAINTY, strategy.member_k, jobs) == first
    finally:
        pool.close()


def test_a_pool_needs_a_worker():
    with pytest.raises(ValueError, match="workers = 0: must be an integer >= 1"):
        MemberPool(config.load(), 0)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except FileNotFoundError:
        return False


def test_the_workers_and_their_fork_server_end_with_a_process_killed_outright(tmp_path):
    """A process that started a pool and is killed by SIGKILL leaves no process behind: its
    workers see it gone (``pool.watch_owner``) and end, and the fork server with them."""
    script = tmp_path / "owner.py"
    script.write_text(
        "import os, signal, sys\n"
        "from multiprocessing import forkserver\n"
        "from hop_sim import config\n"
        "from hop_sim.control import strategy\n"
        "from hop_sim.control.pool import MemberPool\n"
        "if __name__ == '__main__':\n"
        "    pool = MemberPool(config.load(), 2)\n"
        "    pool.start(strategy.RestUncertainty(members=2))\n"
        "    pids = [*pool._executor._processes, forkserver._forkserver._forkserver_pid]\n"
        "    print(' '.join(map(str, pids)), flush=True)\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    pids = [int(p) for p in proc.stdout.split()]
    assert len(pids) == 3 and all(pid > 0 for pid in pids)
    deadline = time.monotonic() + 20.0
    while any(_alive(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in pids)
