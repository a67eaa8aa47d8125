"""Running one `hop` command in-process and classifying how it ended (the CLI's contract).

Every command ends in exactly one of three ways: exit 0 with a valid result, exit 2 with one
stderr line ``hop: ...`` naming the bad input, or exit 1 with one line naming the failure. A
traceback, an exception escaping ``cli.main`` or any other exit code breaks the contract.

``HOP_FUZZ_EXAMPLES`` multiplies every test's example budget (default 1, the CI budget);
``HOP_FUZZ_RANDOM=1`` draws fresh examples each run instead of the fixed derandomized ones.
"""

from __future__ import annotations

import contextlib
import io
import os
import warnings
from collections import Counter
from dataclasses import dataclass

from hypothesis import HealthCheck, settings

from hop_sim import cli

VALID = "exit 0 valid"
BAD_INPUT = "exit 2 bad input"
RUN_FAILED = "exit 1 run failed"

SCALE = float(os.environ.get("HOP_FUZZ_EXAMPLES", "1").rstrip("x") or 1)
RANDOM = os.environ.get("HOP_FUZZ_RANDOM", "") not in ("", "0")


def fuzz_settings(examples: int, deadline_ms: int = 5000) -> settings:
    """Hypothesis settings for ``examples`` CI examples, scaled by ``HOP_FUZZ_EXAMPLES``."""
    return settings(max_examples=max(1, int(examples * SCALE)), deadline=deadline_ms, derandomize=not RANDOM,
                    database=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
                    print_blob=True)


@dataclass(frozen=True)
class Ended:
    """How one command ended: its exit code, what it printed, and the warnings it raised."""

    argv: list[str]
    code: int
    stdout: str
    stderr: str
    warnings: tuple[str, ...]

    def describe(self) -> str:
        return f"hop {' '.join(self.argv)!s} -> exit {self.code}\nstdout: {self.stdout!r}\nstderr: {self.stderr!r}"


def run_hop(argv: list[str]) -> Ended:
    """``cli.main(argv)`` with stdout, stderr and warnings captured; an exception escaping it
    (``SystemExit`` from argparse included, as the console script would exit) fails the test
    with the command that raised it."""
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        warnings.simplefilter("always")
        try:
            code = cli.main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    return Ended(argv, code, out.getvalue(), err.getvalue(),
                 tuple(f"{w.category.__name__}: {w.message}" for w in caught))


def classify(ended: Ended, allowed_notes: tuple[str, ...] = (), partial_output: bool = False) -> str:
    """The outcome class of a command that ended within the contract (exit 0 results are
    checked by the caller); fails the test, naming the command, otherwise. Python warnings
    are not part of the check (``Ended.warnings`` keeps them; the integrator's are a known
    failure tested on their own). ``allowed_notes``:
    stderr line prefixes a command may print besides its one line (e.g. a file's unused keys);
    ``partial_output``: an exit 2 may follow what was printed before the input failed (the
    summary of a truncated recording's readable part)."""
    text = ended.stdout + ended.stderr
    assert "Traceback" not in text, ended.describe()
    # Lines as a terminal shows them: a carriage return or form feed inside a message does not start one.
    lines = [line for line in ended.stderr.split("\n")[:-1] if not line.startswith(allowed_notes)]
    if ended.code == 0:
        assert lines == [], ended.describe()
        return VALID
    if ended.code == 2:
        assert len(lines) == 1 and lines[0].startswith("hop: ") and len(lines[0]) > len("hop: "), ended.describe()
        assert partial_output or ended.stdout == "", ended.describe()
        return BAD_INPUT
    assert ended.code == 1, ended.describe()
    assert len(lines) <= 1, ended.describe()
    return RUN_FAILED


def report(name: str, counts: Counter) -> None:
    """One line with the examples' outcome counts (shown with ``pytest -s``, e.g. ``make fuzz``)."""
    total = sum(counts.values())
    parts = ", ".join(f"{label}: {counts[label]}" for label in (VALID, BAD_INPUT, RUN_FAILED))
    print(f"\n[fuzz] {name}: {total} examples ({parts})")
