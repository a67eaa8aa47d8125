"""The rest ensemble's member hops on worker processes (``MemberPool``).

A rest-aimed plan (``strategy.rest_predictor``, ``strategy.plan_rest``) runs 12 members' trials
and up to three rounds of 12 hops followed to rest, one after the other: 10-40 s on one core.
The members are independent, so the controller node hands them to a pool of processes. A
simulation does not travel between processes (its polyhedra refuse to be rebuilt by pickle);
the configuration does: each worker builds the model from it (``scenario.build``) and the
members from the model (``strategy.member_simulations``) once per ensemble, and runs member
i's hop there. The build is deterministic and a terrain's arithmetic does not depend on what
it computed before (``rockpack.HullTopology``), so a member's hop is the one the node would
have run itself, to the bit.

The workers are forked from a server that imported this module (numpy, scipy, numba and the
simulation) once; they leave Ctrl-C to the process that started them, and end when it has
ended, however it ended (``watch_owner``).
"""

from __future__ import annotations

import functools
import json
import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from hop_sim import scenario
from hop_sim.control.planner import PlanError

__all__ = ["MemberPool", "default_workers", "forked_pool", "watch_owner"]


def default_workers() -> int:
    """One worker per core this process may run on."""
    return len(os.sched_getaffinity(0))


#: How often a worker looks whether the process that started its pool is still there (s).
WATCH_S = 0.5


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has ended (a zombie, ended but not yet reaped, counts)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return True


def watch_owner(owner_pid: int) -> None:
    """A pool worker's initializer: leave Ctrl-C to the process that started the pool
    (``owner_pid``), and end this worker when that process has ended. A pool's workers wait on
    a queue whose other end each of them holds too, so without this they would outlive an owner
    killed outright (SIGKILL), and with them the fork server."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while not _gone(owner_pid):
            time.sleep(WATCH_S)
        os._exit(0)

    threading.Thread(target=watch, name="watch-owner", daemon=True).start()


def forked_pool(workers: int, preload: list[str]) -> ProcessPoolExecutor:
    """``workers`` processes forked from the fork server, which imports ``preload`` (when it is
    not running yet) once for all of them; each worker leaves Ctrl-C to this process and ends
    when this process has (``watch_owner``)."""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(preload)
    return ProcessPoolExecutor(workers, mp_context=context, initializer=watch_owner, initargs=(os.getpid(),))


@functools.lru_cache(maxsize=4)
def _model(config_json: str) -> scenario.Scenario:
    return scenario.build(json.loads(config_json))


@functools.lru_cache(maxsize=4)
def _members(config_json: str, uncertainty) -> list:
    from hop_sim.control import strategy

    return strategy.member_simulations(_model(config_json).simulation, uncertainty)


def _warm(config_json: str, uncertainty) -> None:
    """Build the members and run the model's configured take-off once, loading the compiled
    kernels a member's hop uses; a warm-up that fails leaves them to load at the first hop."""
    try:
        _members(config_json, uncertainty)
        _model(config_json).run(follow="takeoff")
    except Exception:  # noqa: BLE001 - an optimisation only
        pass


def _job(config_json: str, uncertainty, index: int, job, args: tuple):
    return job(_members(config_json, uncertainty)[index], *args)


class MemberPool:
    """``workers`` processes that run rest-ensemble members of the model ``cfg`` (a
    ``config.load`` result, the model's ``Scenario.config``). Started by ``start`` or on first
    use; ``close`` ends them."""

    def __init__(self, cfg: dict[str, Any], workers: int) -> None:
        if not (isinstance(workers, int) and workers >= 1):
            raise ValueError(f"workers = {workers!r}: must be an integer >= 1")
        self.workers = workers
        self._config_json = json.dumps(cfg, sort_keys=True)
        self._executor: ProcessPoolExecutor | None = None

    def start(self, uncertainty=None) -> None:
        """Start the workers now, unless they run already; with ``uncertainty``, each also builds
        its members and loads the compiled kernels while the caller goes on, so that the first
        plan does not wait for them."""
        if self._executor is None:
            self._executor = forked_pool(self.workers, [__name__, "hop_sim.control.strategy"])
            if uncertainty is not None:
                for _ in range(self.workers):
                    self._executor.submit(_warm, self._config_json, uncertainty)

    def map(self, uncertainty, job, jobs: list[tuple | None]) -> list:
        """``job(member i, *jobs[i])`` for each member i of ``uncertainty``'s ensemble, on the
        workers (None where ``jobs[i]`` is None), in member order. A worker that dies is a
        ``PlanError``; the pool starts afresh on the next call."""
        self.start()
        futures = []
        try:
            futures = [None if args is None else self._executor.submit(_job, self._config_json, uncertainty, i, job, args)
                       for i, args in enumerate(jobs)]
            return [None if f is None else f.result() for f in futures]
        except BrokenProcessPool:
            self.close()
            raise PlanError("a worker of the rest ensemble died (killed, out of memory, or unable to start); "
                            "the next plan starts new ones") from None
        except BaseException:
            for f in futures:
                if f is not None:
                    f.cancel()
            raise

    def close(self) -> None:
        """End the workers (the members they were running are dropped)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None
