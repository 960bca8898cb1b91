"""Atomic file writes: the bytes of an artifact (or of a file exported beside it) replace the old file whole.

The bytes go to a temporary ``.<name>.tmp-XXXXXXXX`` in the target folder (one ``os.write`` loop,
``fsync``), which is given the mode ``0666 & ~umask`` and moved over the target with ``os.replace``. A
failed write (full disk, ``ulimit -f``) is one :class:`StorageError` and leaves the previous file and no
temporary behind. Re-exported by :mod:`collocate.artifacts.schema`.
"""

from __future__ import annotations

import errno
import os
import signal
import tempfile
import threading
from pathlib import Path

TMP_MARK = ".tmp-"  # temporary files are ".<name>.tmp-XXXXXXXX" (cleaned by remove_stale_temps)


class StorageError(RuntimeError):
    """A file could not be written (full disk, file-size limit, permissions) or the output folder is
    busy. The message names the file; the previous file is intact (exit 1)."""


def _ignore_sigxfsz() -> None:
    """Make a write past ``ulimit -f`` fail with EFBIG instead of killing the process with SIGXFSZ.

    Signal handlers can only be set from the main thread; in another thread the disposition the main
    thread set (the CLI sets it at start-up) applies.
    """
    if hasattr(signal, "SIGXFSZ") and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


def _umask() -> int:
    """The process umask: from /proc/self/status (Linux ≥ 4.7) without changing it, else by setting
    and restoring it (``os.umask`` is the only portable way to read it)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _file_mode() -> int:
    """``0o666 & ~umask``: the mode ``open(..., "w")`` would give (mkstemp creates 0600)."""
    return 0o666 & ~_umask()


def write_bytes_atomic(data: bytes, path: str | os.PathLike[str], tmp_dir: str | os.PathLike[str] | None = None) -> Path:
    """Write ``data`` to ``path`` atomically and return the path.

    The bytes go to ``.<name>.tmp-XXXXXXXX`` in ``tmp_dir`` (default: the target's folder; it must be on
    the same file system) with one ``os.write`` loop and ``fsync``; the file gets ``0666 & ~umask`` and
    replaces ``path`` with ``os.replace``. Used for artifacts and the files exported beside them.

    Raises
    ------
    StorageError
        The write failed (EFBIG under ``ulimit -f``, ENOSPC, EACCES, ...): the temporary is removed and
        the previous file is intact.
    """
    target = Path(path)
    _ignore_sigxfsz()
    tmp: str | None = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}{TMP_MARK}", dir=tmp_dir or target.parent)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fchmod(fd, _file_mode())
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
        tmp = None
    except OSError as exc:
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        hint = " (file-size limit, see `ulimit -f`)" if exc.errno == errno.EFBIG else ""
        raise StorageError(f"{target}: could not be written: {reason}{hint}; any previous file is unchanged") from None
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
    return target


def remove_stale_temps(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files (``.<name>.tmp-*``) a killed stage left in ``folder``; return them.

    Call it only while holding the folder's lock (:func:`collocate.stages.runner.folder_lock`), so that no
    live write's temporary is removed.
    """
    removed = []
    root = Path(folder)
    if root.is_dir():
        for p in sorted(root.glob(f".*{TMP_MARK}*")):
            if p.is_file() and not p.is_symlink():
                p.unlink(missing_ok=True)
                removed.append(p)
    return removed
