"""Writing files so that an interruption never leaves a truncated or mixed result.

Every file the library writes (``.npz``, JSON, VTK, PNG, saved operators, the generated
docs) goes through :func:`atomic_write`: the bytes go to a temporary file in the same
directory (``.<name>.<random>.tmp``, created exclusively, so no symlink is followed),
which is flushed to disk and renamed over the destination. A reader sees the old file or
the new one, never a part; an existing symlink at the destination is replaced, its target
left untouched; on any exception (``KeyboardInterrupt`` included) the temporary file is
removed and the destination is as it was.

:class:`StagedFiles` does the same for a set of files that belong together (a scene's
results, a report and its figures): each is written to its temporary file, and only when
all are complete are they renamed into place, the ``last`` one (a manifest) at the end.

Examples
--------
>>> import pathlib, tempfile
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> with atomic_write(d / "a.txt", "w") as fh:
...     _ = fh.write("new")
>>> (d / "a.txt").read_text(), sorted(p.name for p in d.iterdir())
('new', ['a.txt'])
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from pathlib import Path

__all__ = ["TEMPORARY_SUFFIX", "StagedFiles", "atomic_write", "file_digest", "large_output_note"]

#: Suffix of the temporary files (``.<name>.<random>.tmp``).
TEMPORARY_SUFFIX = ".tmp"

#: Outputs at least this large are announced with their size before they are written.
LARGE_OUTPUT_BYTES = 100 * 10**6


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_MODE = 0o666 & ~_umask()


def _temporary(path: Path, mode: str, encoding: str | None):
    """A new temporary file beside ``path``: ``(file object, temporary path)``."""
    if path.is_dir() and not path.is_symlink():
        raise IsADirectoryError(f"{path} is a directory, not a file that can be written")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                               suffix=TEMPORARY_SUFFIX)
    try:
        return os.fdopen(fd, mode, encoding=encoding), Path(tmp)
    except BaseException:
        os.close(fd)
        os.unlink(tmp)
        raise


def file_digest(path) -> str | None:
    """SHA-256 of a regular file's bytes (hex), or None for a symlink or a missing file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    str or None
    """
    path = Path(path)
    if path.is_symlink() or not path.is_file():
        return None
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _finish(fh, tmp: Path) -> None:
    """Flush ``fh`` to disk, close it and give ``tmp`` the usual permissions."""
    fh.flush()
    os.fsync(fh.fileno())
    fh.close()
    os.chmod(tmp, _MODE)


@contextlib.contextmanager
def atomic_write(path, mode: str = "wb", *, encoding: str | None = None):
    """Open ``path`` for writing through a temporary file renamed into place on success.

    Parameters
    ----------
    path : str or Path
        Destination (its directory is made if missing). An existing symlink there is
        replaced by the new file; its target is not written.
    mode : {"wb", "w"}, optional
        Binary or text.
    encoding : str, optional
        For text mode (default UTF-8).

    Yields
    ------
    file object
        Write to it; the destination changes only when the ``with`` block ends without
        an exception.
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"mode must be 'wb' or 'w', got {mode!r}")
    path = Path(path)
    fh, tmp = _temporary(path, mode, encoding or (None if "b" in mode else "utf-8"))
    try:
        yield fh
        _finish(fh, tmp)
        os.replace(tmp, path)
    except BaseException:
        fh.close()
        tmp.unlink(missing_ok=True)
        raise


class StagedFiles:
    """Files of one directory written to temporaries and renamed into place together.

    Use as a context manager: :meth:`open` each file, and when the ``with`` block ends
    without an exception every file is renamed into place (the one named ``last``
    after all others); on an exception every temporary file is removed and the
    directory is left as it was.

    Parameters
    ----------
    directory : str or Path
        Made if missing.
    last : str, optional
        A file name (e.g. a manifest) renamed after every other.

    Attributes
    ----------
    directory : Path
    files : list of Path
        Destinations written, in the order they were opened (after the ``with``).
    digests : dict of str to str
        SHA-256 (:func:`file_digest`) of each file once it is complete, by name: what a
        manifest records, so that a later run replaces or removes only what it wrote.
    """

    def __init__(self, directory, *, last: str | None = None):
        self.directory = Path(directory)
        self.last = last
        self._staged: dict[str, Path] = {}
        self.files: list[Path] = []
        self.digests: dict[str, str] = {}

    @contextlib.contextmanager
    def open(self, name: str, mode: str = "wb", *, encoding: str | None = None):
        """A temporary file for ``directory / name`` (a plain file name).

        Yields
        ------
        file object
        """
        if Path(name).name != name or name in ("", ".", ".."):
            raise ValueError(f"name must be a plain file name, got {name!r}")
        if name in self._staged:
            raise ValueError(f"{name!r} is written twice")
        fh, tmp = _temporary(self.directory / name, mode,
                             encoding or (None if "b" in mode else "utf-8"))
        self._staged[name] = tmp
        try:
            yield fh
            _finish(fh, tmp)
            self.digests[name] = file_digest(tmp)
        except BaseException:
            fh.close()
            raise

    def __enter__(self) -> StagedFiles:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is not None:
            self.discard()
            return
        names = sorted(self._staged, key=lambda n: n == self.last)
        for name in names:
            os.replace(self._staged[name], self.directory / name)
        self.files = [self.directory / n for n in self._staged]
        self._staged = {}

    def discard(self) -> None:
        """Remove every temporary file (the destinations are untouched)."""
        for tmp in self._staged.values():
            tmp.unlink(missing_ok=True)
        self._staged = {}


def large_output_note(path, nbytes: int) -> str | None:
    """``"writing PATH (707 MiB)"`` for an output of at least 100 MB, else None.

    Parameters
    ----------
    path : str or Path
    nbytes : int
        Its size (an estimate is fine).

    Returns
    -------
    str or None

    Examples
    --------
    >>> large_output_note("ops.npz", 707 * 2**20)
    'writing ops.npz (707 MiB)'
    >>> large_output_note("small.npz", 1000) is None
    True
    """
    if nbytes < LARGE_OUTPUT_BYTES:
        return None
    size = f"{nbytes / 2**30:.2f} GiB" if nbytes >= 2**30 else f"{nbytes / 2**20:.0f} MiB"
    return f"writing {path} ({size})"
