"""One process at a time compiles the rollout kernel into numba's cache; the others wait and load it.

numba compiles a function on its first call in a process and writes it to its on-disk cache, but
two processes that start on a fresh installation (test workers, two commands, a command and the
background compile of ``pbdqp compile``) would each compile the same kernel (20–40 s of a core
each on a 2-core machine). The first call of the rollout in a process therefore holds an exclusive
file lock beside numba's cache of :mod:`.rollout` (:func:`compiling`): a second process blocks on
it until the first has written the cache, then loads what it wrote. The lock is ``fcntl.flock``'s:
the operating system drops it when its holder ends, so a killed compile leaves nothing stale.
Where the cache's folder cannot be read, or ``fcntl`` does not exist (Windows), there is no lock
and each process compiles for itself, as numba does.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock
    fcntl = None

#: the lock file's name in the folder of numba's cache of the rollout kernel
LOCK_NAME = "pbdqp-compiling.lock"


def lock_path() -> Path | None:
    """The lock file beside numba's cache of the rollout kernel, or None without one (numba not
    importable, its cache's folder not known)."""
    from ...kinematics import compiled
    if fcntl is None or not compiled.available():
        return None
    from .rollout import rollout_serial
    try:  # numba's cache layout is not public: its folder is the cache's _cache_path
        folder = Path(rollout_serial._cache._cache_path)
        folder.mkdir(parents=True, exist_ok=True)
    except (AttributeError, OSError):
        return None
    return folder / LOCK_NAME


@contextlib.contextmanager
def compiling(wait: bool = True, path: Path | None = None):
    """Hold the compile lock for the block: yields True when held, False when another process holds
    it and ``wait`` is False (or there is no lock: True, nothing held). With ``wait`` the block
    starts once the process holding it has ended its compile (its cache then on disk). ``path``:
    the lock file (default :func:`lock_path`)."""
    path = lock_path() if path is None else Path(path)
    if path is None:
        yield True
        return
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:  # a read-only cache folder: no lock
        yield True
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())  # who holds it (holder())
        yield True
    finally:
        os.close(fd)  # closing the file drops the lock


def busy(path: Path | None = None) -> bool:
    """Whether another process holds the compile lock at ``path`` (default :func:`lock_path`) now
    (is compiling the kernel)."""
    with compiling(wait=False, path=path) as held:
        return not held


def holder(path: Path | None = None) -> int | None:
    """The process id of the process holding the compile lock at ``path`` (default
    :func:`lock_path`), or None when nobody holds it."""
    path = lock_path() if path is None else Path(path)
    if path is None or fcntl is None or not path.exists():
        return None
    fd = os.open(path, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            text = os.pread(fd, 32, 0).decode(errors="replace").strip()
            return int(text) if text.isdigit() else None
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)
