"""The errors the hop stack raises on purpose, under one root (layer 0: imports nothing of hop_sim).

- ``HopError``: the root; ``except HopError`` catches every error below and nothing else.
- ``ConfigError``: a configuration value out of range, named by its config key, the value
  and the allowed range. Its one-line message is what ``hop`` prints before exiting with
  code 2. It stays a ``ValueError``, as every bad argument to a model class is.
- ``SimulationError``: an integration that failed (diverged, step size underflow, budget of
  right-hand-side evaluations spent, a settle that does not come to rest).

Errors of one concern (studies, plans, recordings) derive from ``HopError`` in their own
module.
"""

from __future__ import annotations

import reprlib
from typing import Final

import numpy as np

__all__ = ["NO_VALUE", "ConfigError", "HopError", "SimulationError"]

NO_VALUE: Final = Ellipsis
"""``ConfigError``'s value when the message shows none: an unreadable file, an unknown key,
a list of the wrong length."""


# How a value shows in a message: whole for what a person writes, cut short (with "...") for
# what no one types, a list of thousands or nested a thousand deep.
_SHOWN = reprlib.Repr()
_SHOWN.maxlevel = 4
_SHOWN.maxlist = _SHOWN.maxtuple = _SHOWN.maxdict = 24
_SHOWN.maxstring = _SHOWN.maxother = _SHOWN.maxlong = 80


class HopError(Exception):
    """Root of the errors the hop stack raises on purpose."""


class ConfigError(HopError, ValueError):
    """A bad configuration value: ``key`` (a config key such as ``contact.poisson_ratio``, or
    the file or ``--set`` text that could not be read), ``value`` as given and ``allowed``,
    a short text of what is allowed.

    The message is one line, ``key = value: allowed`` (``contact.poisson_ratio = 0.6: must be
    in (0, 0.5)``), or ``key: allowed`` when ``value`` is ``NO_VALUE``. Arrays show as nested
    lists, the way they are written in YAML.
    """

    def __init__(self, key: str, value: object, allowed: str) -> None:
        self.key = key
        self.value = value
        self.allowed = allowed
        # A key with a line break or another control character is shown quoted, so the message
        # stays one line.
        key = key if key.isprintable() else repr(key)
        allowed = allowed if allowed.isprintable() else repr(allowed)
        if value is NO_VALUE:
            message = f"{key}: {allowed}"
        else:
            shown = value.tolist() if isinstance(value, np.ndarray) else value
            message = f"{key} = {_SHOWN.repr(shown)}: {allowed}"
        super().__init__(message)

    def __reduce__(self):
        # Studies raise it in worker processes; rebuild it from its fields, not its message.
        return type(self), (self.key, self.value, self.allowed)


class SimulationError(HopError, RuntimeError):
    """The integration failed (diverged, step size underflow, non-finite state)."""
