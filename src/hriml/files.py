"""File helpers shared across hriml: results are written atomically, so a crash never leaves half a file.

Outside the stage packages (data, models, training, runtime, sensing, robot, sim), depending on nothing in
hriml, so every stage may use it without breaking the one-way import order.

Every writer here goes through :func:`atomic_path`: a temporary file in the target folder, given the usual
permissions (``0666 & ~umask``, e.g. 0644 under umask 022, not mkstemp's 0600, so other users on the robot can
read it), flushed to disk, then ``os.replace``-d over the target. Several files that belong together (an
ONNX export and its sidecars) nest one :func:`atomic_path` per file: the innermost is replaced first.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "atomic_write", "atomic_write_text", "default_file_mode"]


def default_file_mode() -> int:
    """The mode a newly created file gets under the process's umask: ``0o666 & ~umask``."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _fsync(path: str) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write to (by name: ``onnx.save``, ``torch.onnx.export``, ...).

    On a normal exit the temporary file gets the usual permissions (:func:`default_file_mode`), is synced to
    disk and ``os.replace``-d over ``path``; on any error it is removed and ``path`` is left as it was. The
    folder is created if needed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, default_file_mode())
        _fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write(path: str | Path, write: Callable[[str], None]) -> None:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then move it over ``path`` (:func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        write(str(tmp))


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_path`)."""
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
