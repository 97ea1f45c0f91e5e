"""Saving and loading assembled operators (``.npz`` with the parameters that made them).

A saved file holds each assembled matrix (CSR arrays) and a *fingerprint*: the
parameters (h, delta, coordinate system, kernel, correction, dtype, sizes) and
SHA-256 digests of the points, volumes and targets. :func:`load_operators`
puts the matrices into an :class:`~sparse_meshfree.operators.Operators` cache
only when every entry of the fingerprint matches; a changed parameter
invalidates the saved copy (the mismatch is logged and nothing is loaded).
"""

from __future__ import annotations

import hashlib
import json
import logging
import zipfile
from pathlib import Path

import numpy as np
from scipy import sparse

__all__ = ["FORMAT_VERSION", "fingerprint", "load_operators", "save_operators"]

log = logging.getLogger(__name__)

FORMAT_VERSION = 1


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def fingerprint(ops) -> dict:
    """The parameters that determine the matrices of ``ops``.

    Parameters
    ----------
    ops : Operators

    Returns
    -------
    dict
        JSON-serialisable.
    """
    from .. import __version__

    return {
        "format": FORMAT_VERSION,
        "version": __version__,
        "h": ops.h,
        "delta": ops.delta,
        "coords": ops.coords.name,
        "kernel": ops.kernel.name,
        "correction": ops.correction.order,
        "correction_options": repr(ops.correction),
        "dtype": ops.dtype.name,
        "n_particles": ops.n_particles,
        "n_targets": ops.n_targets,
        "dim": ops.dim,
        "points": _digest(ops.particles.points),
        "volumes": _digest(ops.particles.volumes),
        "targets": _digest(np.asarray(ops.targets, dtype=np.int64)),
    }


def save_operators(ops, path, names=None) -> Path:
    """Write the assembled matrices of ``ops`` and their fingerprint.

    Parameters
    ----------
    ops : Operators
    path : str or Path
        Destination ``.npz``.
    names : iterable of str, optional
        Operators to save (assembled first if needed); default: every assembled one.

    Returns
    -------
    Path
    """
    names = tuple(ops.assembled if names is None else names)
    mats = ops.assemble(*names) if names else {}
    arrays = {"fingerprint": np.array(json.dumps(fingerprint(ops))),
              "names": np.array(list(mats), dtype=str)}
    for name, m in mats.items():
        arrays[f"{name}.data"] = m.data
        arrays[f"{name}.indices"] = m.indices
        arrays[f"{name}.indptr"] = m.indptr
        arrays[f"{name}.shape"] = np.array(m.shape, dtype=np.int64)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **arrays)
    log.info("saved %s to %s", ", ".join(mats) or "nothing", path)
    return path


def load_operators(ops, path) -> tuple[str, ...]:
    """Load saved matrices into ``ops`` when they were made with the same parameters.

    Parameters
    ----------
    ops : Operators
    path : str or Path
        A file written by :func:`save_operators`.

    Returns
    -------
    tuple of str
        Names loaded; empty when the file is missing, unreadable (a warning is
        logged, e.g. for a truncated file) or its fingerprint differs (a changed
        parameter invalidates the saved copy; the difference is logged).
    """
    path = Path(path)
    if not path.exists():
        log.info("no saved operators at %s", path)
        return ()
    try:
        with path.open("rb") as fh:
            return _load_into(ops, fh, path)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        log.warning("%s is not a readable saved-operator file (%s); ignored", path, exc)
        return ()


def _load_into(ops, fh, path: Path) -> tuple[str, ...]:
    """:func:`load_operators` on an open file."""
    z = np.load(fh, allow_pickle=False)
    if not isinstance(z, np.lib.npyio.NpzFile):
        log.warning("%s is not a saved-operator file (a single .npy array); ignored", path)
        return ()
    with z:
        try:
            saved = json.loads(str(z["fingerprint"]))
        except (KeyError, ValueError, zipfile.BadZipFile, OSError):
            log.warning("%s is not a saved-operator file; ignored", path)
            return ()
        now = fingerprint(ops)
        changed = sorted(k for k in set(now) | set(saved) if now.get(k) != saved.get(k))
        if changed:
            log.info("saved operators at %s are stale (changed: %s); not loaded", path,
                     ", ".join(f"{k}: {saved.get(k)!r} -> {now.get(k)!r}" for k in changed))
            return ()
        loaded = {}
        for name in z["names"].tolist():
            m = sparse.csr_array((z[f"{name}.data"], z[f"{name}.indices"], z[f"{name}.indptr"]),
                                 shape=tuple(z[f"{name}.shape"].tolist()))
            m.has_canonical_format = True
            loaded[name] = m
    ops.adopt(loaded)
    log.info("loaded %s from %s", ", ".join(loaded), path)
    return tuple(loaded)
