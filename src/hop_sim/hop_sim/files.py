"""Output files written whole or not at all (layer 0: imports nothing of hop_sim).

Every file the stack writes as a final product (a study's ``results.csv``, ``report.md``,
``summary.json`` and figures, ``hop takeoff --plot``, ``hop plot``, ``hop terrain --export``) is
written by ``replacing``: into a new temporary file in the target's folder (created exclusively,
never through a link, with the permissions a plain ``open`` would give), flushed to disk, then
moved onto the final name with ``os.replace``. So:

- a reader sees the old file or the new one, never a part of either; a write that fails or is
  interrupted leaves the old file as it was and no temporary file behind;
- a symbolic link at the final name is replaced by the new file: the link's target is never
  written (``os.replace`` renames onto the link itself, it does not follow it);
- a folder at the final name is an ``OSError`` (``IsADirectoryError``), as for ``open``.

Errors are those of the file system (``OSError``), for the caller to name the command-line option.
"""

from __future__ import annotations

import contextlib
import errno
import os
import pathlib
import secrets
from collections.abc import Iterator
from typing import IO, Any

__all__ = ["probe_folder", "replacing", "save_figure", "write"]

#: How many random temporary names to try before giving up (each is 48 random bits).
_ATTEMPTS = 100
# A temporary name keeps at most this much of the final name, so that it stays within NAME_MAX.
_NAME_KEPT = 200


def _create(folder: pathlib.Path, name: str) -> tuple[int, pathlib.Path]:
    """A new empty file ``folder/.name.<random>.tmp``, opened for writing; (descriptor, path)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
    for _ in range(_ATTEMPTS):
        tmp = folder / f".{name[:_NAME_KEPT]}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(folder))


def _sync_folder(folder: pathlib.Path) -> None:
    """Make the rename in ``folder`` durable (best effort: not every file system allows it)."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def replacing(path: str | os.PathLike, mode: str = "w", *, newline: str | None = None) -> Iterator[IO[Any]]:
    """A file object to write ``path``'s new content to (``mode`` ``"w"``: UTF-8 text, ``"wb"``:
    bytes; ``newline`` as for ``open``); on leaving the block without an error it replaces
    ``path`` (module docstring), on an error it is removed and ``path`` stays as it was."""
    if mode not in ("w", "wb"):
        raise ValueError(f"mode {mode!r}: must be 'w' or 'wb'")
    path = pathlib.Path(path)
    if path.name in ("", ".", ".."):
        raise IsADirectoryError(errno.EISDIR, "not a file name", str(path))
    folder = path.parent
    try:
        fd, tmp = _create(folder, path.name)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        if mode == "wb":
            handle = os.fdopen(fd, "wb")
        else:
            handle = os.fdopen(fd, "w", encoding="utf-8", newline=newline)
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.errno is not None and str(tmp) in (exc.filename, exc.filename2):
            # Name the file the caller asked for, not the temporary one.
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise
    _sync_folder(folder)


def write(path: str | os.PathLike, data: str | bytes) -> pathlib.Path:
    """Replace ``path`` by ``data`` (text is written as UTF-8); ``path``."""
    with replacing(path, "wb") as handle:
        handle.write(data.encode("utf-8") if isinstance(data, str) else data)
    return pathlib.Path(path)


def save_figure(fig: Any, path: str | os.PathLike, **savefig: Any) -> pathlib.Path:
    """Replace ``path`` by the matplotlib figure ``fig`` in the format its suffix names
    (matplotlib's default format without one); ``savefig``: ``Figure.savefig``'s options."""
    path = pathlib.Path(path)
    fmt = path.suffix.lower().lstrip(".") or None
    with replacing(path, "wb") as handle:
        fig.savefig(handle, format=fmt, **savefig)
    return path


def probe_folder(folder: str | os.PathLike) -> None:
    """Create and remove a temporary file in ``folder``: ``OSError`` if files cannot be made there."""
    fd, tmp = _create(pathlib.Path(folder), "write-probe")
    os.close(fd)
    os.unlink(tmp)
