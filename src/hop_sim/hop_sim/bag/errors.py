"""The errors of the MCAP layer; each message names the file or the type and what is wrong."""

from hop_sim.errors import HopError


class RecordingError(HopError):
    """A recording cannot be started or a definition cannot be found; the message says why."""


class ReplayError(HopError):
    """The recording cannot be read (missing, empty, not an MCAP) or the request is invalid."""


class DamagedRecordingError(ReplayError):
    """A part of a recording fails its checks: a chunk's sizes, compression or CRC32, a record
    that does not parse, a message that does not decode as its type; the message says where."""
