"""The compiled kernels of a run, loaded once in the local workers' fork server.

Importing this module runs a take-off on flat ground and one from a settled start on a small
field of 5-6 cm rocks: each call of a numba kernel the first time in a process loads it from
numba's disk cache (about 1 s for the 19 a study's run uses, on this project's 2-core machine).
``runner`` has the fork server import it, so every worker forked from the server starts with
them loaded instead of loading them itself at its first run, both workers at once; and
``runner.start_local_workers`` starts the server while the main process is still importing and
checking the study file, so the loading happens beside that work instead of after it.

A warm-up that fails (a configuration this version cannot build) is skipped: the workers then
load what they need as they would without it. The fork server only survives an import that
does not raise.
"""

from __future__ import annotations

import time

#: How long the warm-up took (s), or None if it failed; for benchmarks.
SECONDS: float | None = None


def warm_up() -> float:
    """Run the two take-offs; their wall time (s)."""
    from hop_sim import config, scenario

    started = time.perf_counter()
    base = config.load()
    for terrain in ({"terrain.preset": "flat"},
                    {"terrain.preset": "rocks_5_6cm", "terrain.size_m": 1.0, "terrain.seed": 0}):
        scenario.build({**base, **terrain}).run(follow="takeoff")
    return time.perf_counter() - started


try:
    SECONDS = warm_up()
except Exception:  # noqa: BLE001 - an optimisation only: a server that raised would serve no worker
    SECONDS = None
