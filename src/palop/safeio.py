"""The one way palop writes a file: never through a link, never outside the folder it names.

Every file palop writes in a run or experiment folder goes through :func:`atomic_write`: the data go
to a new temporary file beside the target, opened with ``O_CREAT | O_EXCL | O_NOFOLLOW`` (a name
planted there, a link included, makes the open fail instead of writing elsewhere), flushed, synced
and renamed over the target. A target that is a symlink is refused: the rename would replace the
link, but a folder that holds links where palop writes has been tampered with, and saying so is
better than guessing. :func:`open_nofollow` opens a file to append or lock the same way.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from .errors import ConfigError

__all__ = ["atomic_write", "atomic_file", "open_nofollow", "read_text", "UnsafePathError", "MAX_TEXT"]

MAX_TEXT = 64 * 1024 * 1024  # bytes: the largest text input (a PDDL file, a pairs file) palop reads

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


class UnsafePathError(ConfigError):
    """A path palop would write is a link (or its temporary name is taken): refused, nothing written."""


def _check_target(path: Path | str) -> None:
    if os.path.islink(path):
        raise UnsafePathError(f"{path} is a symbolic link; palop does not write through links (remove it)")


def _open_temporary(path: Path | str) -> tuple[str, int]:
    """A new temporary file beside ``path`` (its name and descriptor), opened so that nothing planted
    at the name, a link included, is written through."""
    head, name = os.path.split(os.fspath(path))
    tmp = os.path.join(head, f".{name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        return tmp, os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW, 0o644)
    except FileExistsError:
        raise UnsafePathError(f"{tmp} exists already; refusing to write {path} through it") from None


@contextmanager
def _replacing(path: Path | str) -> Iterator[tuple[str, int]]:
    """A temporary file beside ``path`` (name, descriptor) that replaces it when the block ends
    without error (and is removed when it does not); ``path`` must not be a link, before or after."""
    _check_target(path)
    tmp, fd = _open_temporary(path)
    ok = False
    try:
        yield tmp, fd
        _check_target(path)
        os.replace(tmp, path)
        ok = True
    finally:
        if not ok:
            Path(tmp).unlink(missing_ok=True)


@contextmanager
def atomic_file(path: Path | str, binary: bool = True, sync: bool = True) -> Iterator[IO[Any]]:
    """A file handle whose contents replace ``path`` atomically when the block ends without error.

    ``sync`` flushes the contents to the disk before the rename (a power cut then leaves the old file
    or the new one); without it a killed process still leaves one or the other, and only a power cut
    may lose the newest contents (what a dataset's crops accept: see ``Dataset.add``)."""
    with _replacing(path) as (_, fd):
        handle = os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", encoding="utf-8", newline="")
        with handle as fh:
            yield fh
            fh.flush()
            if sync:
                os.fsync(fh.fileno())


def atomic_write(
    path: Path | str, data: bytes | bytearray | memoryview | str | Callable[[IO[Any]], None], sync: bool = True
) -> Path:
    """Write ``data`` (bytes, text, or a function that writes to a binary handle) to ``path`` atomically
    (``sync``: as :func:`atomic_file`)."""
    if isinstance(data, bytes | bytearray | memoryview):  # the same steps as atomic_file, without a file object
        _write_bytes(os.fspath(path), data, sync)
        return Path(path)
    path = Path(path)
    binary = not isinstance(data, str)
    with atomic_file(path, binary=binary, sync=sync) as fh:
        if callable(data):
            data(fh)
        else:
            fh.write(data)
    return path


def _write_bytes(path: str, data: bytes | bytearray | memoryview, sync: bool) -> None:
    """:func:`atomic_file` for bytes, written with the os module's calls (no file object: a dataset
    writes thousands of small crops, about a tenth of a millisecond less each)."""
    with _replacing(path) as (_, fd):
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
            if sync:
                os.fsync(fd)
        finally:
            os.close(fd)


def open_nofollow(path: Path | str, mode: str = "a+", buffering: int = -1) -> IO[Any]:
    """Open ``path`` to append (and read), creating it, without following a link at it
    (``buffering=1``: each line reaches the file as it is written, as a trace's must)."""
    path = Path(path)
    flags = os.O_RDWR | os.O_CREAT | os.O_APPEND | _NOFOLLOW
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as e:
        if path.is_symlink():
            raise UnsafePathError(
                f"{path} is a symbolic link; palop does not write through links (remove it)"
            ) from None
        raise ConfigError(f"cannot open {path}: {e.strerror or e}") from None
    return os.fdopen(fd, mode, buffering=buffering, encoding="utf-8")


def read_text(path: Path | str, what: str = "file", limit: int = MAX_TEXT) -> str:
    """A UTF-8 text file, read whole: a ConfigError naming it when it is missing, not a regular file
    (``/dev/zero``, a folder), larger than ``limit`` bytes, or not UTF-8 (with the byte offset)."""
    path = Path(path)
    try:
        if not path.is_file():
            raise ConfigError(f"{path}: not a regular file (a {what} is read from a file)")
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as e:
        raise ConfigError(f"cannot read {what} {path}: {e.strerror or e}") from None
    if len(data) > limit:
        raise ConfigError(f"{path}: larger than {limit // (1024 * 1024)} MiB, the most a {what} may be")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text (byte {e.start}: {data[e.start : e.start + 1]!r})") from None
