"""Writing output files safely: every file the package writes goes through here.

* :func:`check_target`: an existing target must be a regular file.  A symlink, FIFO, device,
  socket or directory is refused (:class:`OutputFileError`) and left untouched.
* :func:`replacing`: the new content is written to a temporary file in the target's folder
  (``.<name>.<random>.part``), flushed, fsync'ed and closed, then renamed over the target
  (``os.replace``, atomic on POSIX).  A failed write (ENOSPC, EIO, EFBIG ...) or any exception
  removes the temporary file and raises :class:`OutputFileError` in one line; the target keeps
  its old content.
* :func:`open_new_regular`: for incremental writers (the recorder's bags), which cannot write
  to a temporary file without losing the crash-safety of writing in place: the target is
  checked the same way and opened with ``O_NOFOLLOW`` (a symlink swapped in after the check is
  refused by the kernel) and ``O_NONBLOCK`` (a FIFO never blocks the open).
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from pathlib import Path


class OutputFileError(OSError):
    """An output file cannot be written; one line saying which file and why."""

    def __str__(self):
        return self.args[0] if self.args else ""


_KINDS = ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISFIFO, "a FIFO"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a directory"))


def check_target(path) -> Path:
    """``path`` as a Path if it is absent or a regular file; else :class:`OutputFileError`."""
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return path
    except OSError as exc:
        raise OutputFileError(f"cannot write {path}: {exc.strerror}") from exc
    if stat.S_ISREG(mode):
        return path
    kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
    raise OutputFileError(f"refusing to write {path}: it is {kind}, not a regular file "
                          "(left untouched)")


def _describe(path: Path, exc: OSError) -> str:
    """One line naming the target (not the temporary file) and the OS error."""
    reason = exc.strerror or (os.strerror(exc.errno) if exc.errno else str(exc))
    return f"cannot write {path}: {reason} (nothing written)"


@contextlib.contextmanager
def replacing(path):
    """``with replacing(path) as tmp:`` write the whole file to ``tmp`` (a Path, created
    empty); on leaving the block it is fsync'ed and renamed to ``path``.  On an exception the
    temporary file is removed; OS errors become one-line :class:`OutputFileError`."""
    path = check_target(path)
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = parent / f".{path.name}.{secrets.token_hex(4)}.part"
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644))
    except OSError as exc:
        raise OutputFileError(_describe(path, exc)) from exc
    try:
        yield tmp
        _sync(tmp)
        check_target(path)       # still not swapped for a symlink, FIFO or device
        os.replace(tmp, path)
    except OutputFileError:
        _remove(tmp)
        raise
    except OSError as exc:
        _remove(tmp)
        raise OutputFileError(_describe(path, exc)) from exc
    except BaseException:
        _remove(tmp)
        raise


@contextlib.contextmanager
def replacing_text(path, newline: str | None = None):
    """``with replacing_text(path) as fh:`` a text file written through :func:`replacing`;
    its close (where buffered writes fail on a full disk) is checked inside."""
    with replacing(path) as tmp, open(tmp, "w", newline=newline) as fh:
        yield fh


def _sync(tmp: Path) -> None:
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _remove(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def open_new_regular(path, flags: int = os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
                     mode: int = 0o644) -> int:
    """A file descriptor to write ``path`` in place (see the module docstring)."""
    path = check_target(path)
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK, mode)
    except OSError as exc:
        raise OutputFileError(_describe(path, exc)) from exc
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        check_target(path)
        raise OutputFileError(f"refusing to write {path}: not a regular file")
    os.set_blocking(fd, True)
    return fd
