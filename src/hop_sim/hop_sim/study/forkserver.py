"""The fork server a study's local Dask workers are forked from, and starting it early.

A local worker forked from a server that has already imported the task code and loaded the
compiled kernels starts in a fraction of a second; one spawned afresh imports them itself
(``runner._preload_forkserver`` has the measured figures). ``start`` launches the server in its
own process and returns at once: ``hop study`` calls it first, so the server's imports and the
kernels' loading (``STUDY_PRELOAD``) run beside the main process's own imports and its checks
of the study file. This module imports nothing of the project, so that calling it costs nothing.

The server is the process's one ``multiprocessing`` fork server: whatever asks for it later (the
LocalCluster's nannies, ``ensemble``'s pool) gets it with the modules it was started with.
"""

from __future__ import annotations

import multiprocessing
from multiprocessing import forkserver

#: What the server imports before it forks a worker, in order: Dask's worker, the task code
#: (hop_sim, numpy, scipy, numba with it) and ``warm``, whose import loads the compiled kernels.
STUDY_PRELOAD = ("distributed", "hop_sim.study.tasks", "hop_sim.study.warm")


def set_preload() -> None:
    """Make ``STUDY_PRELOAD`` the server's list, if it is not running yet."""
    multiprocessing.get_context("forkserver").set_forkserver_preload(list(STUDY_PRELOAD))


def start() -> None:
    """Start the server now, with ``STUDY_PRELOAD``, unless it runs already; returns at once
    (the server imports in its own process; the first worker asked for waits for it)."""
    set_preload()
    forkserver.ensure_running()
