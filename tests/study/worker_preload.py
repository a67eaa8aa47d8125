"""Preloaded by the Dask workers of tests/study/test_cluster.py (``dask worker --preload``).

Two things a test sees from outside the worker:

- every rock field the worker builds (``scenario.terrain_from_config`` on a preset other than
  ``flat``) is one line ``host:pid<TAB>preset<TAB>seed`` appended to the file named by
  ``HOP_TERRAIN_LOG``, the ``host:pid`` as a study row's ``worker`` column has it;
- a task holding a run of the part ``worker_killer`` ends the worker process at once
  (``os._exit``), as a crash in native code would; half a second after the task starts, so
  that the worker has reported the tasks it finished before.
"""

import os
import socket
import time

from hop_sim import scenario
from hop_sim.study import tasks

KILLER_PART = "worker_killer"


def dask_setup(worker) -> None:
    build, execute_task = scenario.terrain_from_config, tasks.execute_task
    log = os.environ["HOP_TERRAIN_LOG"]
    me = f"{socket.gethostname()}:{os.getpid()}"

    def logged_build(cfg):
        terrain = build(cfg)
        if cfg["terrain.preset"] != "flat":
            with open(log, "a") as f:
                f.write(f"{me}\t{cfg['terrain.preset']}\t{cfg['terrain.seed']}\n")
        return terrain

    def crashing_execute_task(runs):
        if any(run.part == KILLER_PART for run in runs):
            time.sleep(0.5)
            os._exit(70)
        return execute_task(runs)

    scenario.terrain_from_config = logged_build
    tasks.execute_task = crashing_execute_task
