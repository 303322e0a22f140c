"""Output files written atomically: a temporary name in the same folder, then a rename.

A reader (another process, a second ``pbdqp run`` into the same folder, a browser reloading a
page) sees either the previous file whole or the new one whole, never a half-written one, and an
interrupted write leaves the previous file in place. The temporary names are unique per call
(:func:`tempfile.mkstemp`), so two processes writing into one folder never touch each other's.
Files get the mode an ordinary ``open(path, "w")`` would give (0o666 less the umask), not
mkstemp's 0o600.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_write(path, binary: bool = False, newline: str | None = None):
    """A file object open for writing whose content replaces ``path`` when the block ends without an
    exception (text in UTF-8 unless ``binary``; ``newline`` as :func:`open`'s, e.g. "" for the csv
    module); on an exception ``path`` is left as it was and the temporary file removed."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8", "newline": newline})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text(path, text: str) -> Path:
    """``path`` holds ``text`` (UTF-8), written atomically (:func:`atomic_write`)."""
    with atomic_write(path) as fh:
        fh.write(text)
    return Path(path)


def save_figure(fig, path, dpi: int = 110) -> Path:
    """A matplotlib figure saved atomically as ``path`` (its format from the suffix)."""
    path = Path(path)
    with atomic_write(path, binary=True) as fh:
        fig.savefig(fh, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    return path


def check_writable(folder) -> None:
    """Create ``folder`` (and its parents) and check that a file can be written into it, with a
    probe of a unique name (two processes probing one folder never remove each other's); an
    OSError when not."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd, probe = tempfile.mkstemp(prefix=".write-test-", dir=folder)
    os.close(fd)
    os.unlink(probe)
