"""Saving and loading assembled operators (``.npz`` with the parameters that made them).

A saved file holds each assembled matrix (CSR arrays) and a *fingerprint*: the
parameters (h, delta, coordinate system, kernel, correction, dtype, sizes),
SHA-256 digests of the points, volumes and targets, and a SHA-256 digest of each
matrix's arrays. :func:`load_operators` puts the matrices into an
:class:`~sparse_meshfree.operators.Operators` cache only when every parameter of
the fingerprint matches (a changed parameter invalidates the saved copy: the
mismatch is logged and nothing is loaded), and only after validating every array
in full: shapes against the particles, ``indptr`` monotone from 0 to nnz, column
indices in range and strictly increasing within each row (canonical CSR), finite
entries of the stored dtype, and the digest. The digest catches accidents, not edits, so
the matrices are then checked against the particles themselves: the neighbour pattern is
searched anew (cheaper than checking the stored pairs, ``tools/hard_cases_report.py
--refusals``) and each matrix must hold exactly its operator's blocks on it (every target
row has its diagonal, no pair missing or added), the Laplacian's rows must sum to 0, and a
random sample of rows is assembled anew and compared. A file that fails any check raises
:class:`SavedOperatorError`, one line naming the file and what is wrong; nothing
is loaded from it (a scene's ``[cache]`` turns that into a warning and assembles
anew). Files are written through :func:`~sparse_meshfree.files.atomic_write`.
"""

from __future__ import annotations

import hashlib
import json
import logging
import zipfile
from pathlib import Path

import numpy as np
from scipy import sparse

from ..files import atomic_write
from ..registry import OPERATOR_NAMES, get_operator

__all__ = ["FORMAT_VERSION", "ROW_SUM_TOLERANCE", "SAMPLED_ROWS", "SavedOperatorError",
           "fingerprint", "load_operators", "matrix_digest", "save_operators", "saved_bytes"]

log = logging.getLogger(__name__)

#: Version 2 added the matrix digests; files of version 1 are stale (reassembled).
FORMAT_VERSION = 2


#: Rows of each loaded matrix assembled anew and compared with the file's (besides the first
#: and the last target): a file whose values were scaled or edited in many rows is caught.
SAMPLED_ROWS = 16

#: A Laplacian row (Eq. 8, every correction: ``sum_j w_ij (f_i - f_j)``) sums to 0; a
#: loaded row whose sum exceeds this fraction of its absolute sum is refused (assembled
#: rows: about 3e-16).
ROW_SUM_TOLERANCE = 1e-10

#: The relative difference allowed between a sampled row and its fresh assembly (the same
#: code gives the same bits; this leaves room for another CPU's rounding).
SAMPLE_TOLERANCE = 1e-12


class SavedOperatorError(ValueError):
    """A saved-operator file that cannot be trusted; the message names the file and why.

    Attributes
    ----------
    foreign : bool
        True when the file is not a saved-operator file at all (unreadable, no
        fingerprint): it is someone else's, and a cache must not overwrite it.
    """

    def __init__(self, message: str, *, foreign: bool = False):
        super().__init__(message)
        self.foreign = foreign


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def matrix_digest(data, indices, indptr, shape) -> str:
    """SHA-256 of a CSR matrix's arrays (their dtypes, shapes and bytes).

    Parameters
    ----------
    data : (nnz,) array
    indices : (nnz,) int array
    indptr : (rows + 1,) int array
    shape : (2,) int array

    Returns
    -------
    str
        Hex digest.
    """
    h = hashlib.sha256()
    for a in (shape, data, indices, indptr):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(memoryview(a.reshape(-1)).cast("B"))
    return h.hexdigest()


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


def _arrays(mats: dict) -> dict:
    arrays = {}
    for name, m in mats.items():
        arrays[f"{name}.data"] = m.data
        arrays[f"{name}.indices"] = m.indices
        arrays[f"{name}.indptr"] = m.indptr
        arrays[f"{name}.shape"] = np.array(m.shape, dtype=np.int64)
    return arrays


def saved_bytes(ops, names=None) -> int:
    """Bytes :func:`save_operators` would write (the matrix arrays; before writing).

    Parameters
    ----------
    ops : Operators
    names : iterable of str, optional
        As for :func:`save_operators` (only those already assembled are counted).

    Returns
    -------
    int
    """
    names = tuple(ops.assembled if names is None else names)
    done = set(ops.assembled)
    mats = ops.assemble(*[n for n in names if n in done]) if names else {}
    return sum(a.nbytes for a in _arrays(mats).values())


def save_operators(ops, path, names=None) -> Path:
    """Write the assembled matrices of ``ops``, their fingerprint and digests.

    Parameters
    ----------
    ops : Operators
    path : str or Path
        Destination ``.npz`` (written to a temporary file and renamed into place).
    names : iterable of str, optional
        Operators to save (assembled first if needed); default: every assembled one.

    Returns
    -------
    Path
    """
    names = tuple(ops.assembled if names is None else names)
    mats = ops.assemble(*names) if names else {}
    arrays = _arrays(mats)
    meta = fingerprint(ops)
    meta["matrices"] = {name: matrix_digest(m.data, m.indices, m.indptr, arrays[f"{name}.shape"])
                        for name, m in mats.items()}
    arrays["fingerprint"] = np.array(json.dumps(meta))
    arrays["names"] = np.array(list(mats), dtype=str)
    path = Path(path)
    with atomic_write(path) as fh:
        np.savez(fh, **arrays)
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
        Names loaded; empty when the file does not exist or its parameters differ from
        those of ``ops`` (a changed parameter, or a file of an older format: the
        difference is logged).

    Raises
    ------
    SavedOperatorError
        The file is unreadable or not a saved-operator file, or an array fails
        validation (missing, wrong dtype or shape, indices out of range or not
        canonical, non-finite entries, a digest that does not match, a pattern that is
        not the particles', Laplacian rows that do not sum to 0, sampled rows that differ
        from a fresh assembly): one line naming the file and the array or row. Nothing is
        loaded; ``foreign`` is True when it is not a saved-operator file at all.
    """
    path = Path(path)
    if not path.exists():
        log.info("no saved operators at %s", path)
        return ()
    try:
        with path.open("rb") as fh:
            return _load_into(ops, fh, path)
    except SavedOperatorError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise SavedOperatorError(f"{path}: not a readable saved-operator file ({text})",
                                 foreign=True) from None


def _fail(path, message, *, foreign=False):
    raise SavedOperatorError(f"{path}: {message}", foreign=foreign)


def _read(z, key: str, path):
    if key not in z.files:
        _fail(path, f"array {key!r} is missing")
    return z[key]


def _integers(a, key, path, ndim=1):
    if a.dtype.kind not in "iu" or a.ndim != ndim:
        _fail(path, f"{key!r} must be a {ndim}-D integer array, got dtype {a.dtype} and shape "
                    f"{a.shape}")
    return a


def _matrix(z, name: str, ops, dtype, digest, path) -> sparse.csr_array:
    """One saved matrix, validated in full (see :func:`load_operators`)."""
    shape = _integers(_read(z, f"{name}.shape", path), f"{name}.shape", path)
    want = ops.expected_shape(name)
    if shape.shape != (2,) or tuple(shape.tolist()) != want:
        _fail(path, f"{name!r} has shape {tuple(shape.tolist())}; these operators need {want}")
    data = _read(z, f"{name}.data", path)
    indices = _integers(_read(z, f"{name}.indices", path), f"{name}.indices", path)
    indptr = _integers(_read(z, f"{name}.indptr", path), f"{name}.indptr", path)
    if data.dtype != dtype or data.ndim != 1:
        _fail(path, f"{name + '.data'!r} must be a 1-D {dtype} array (the fingerprint's dtype), "
                    f"got dtype {data.dtype} and shape {data.shape}")
    rows, cols = want
    nnz = data.size
    if indptr.size != rows + 1:
        _fail(path, f"{name + '.indptr'!r} has {indptr.size} entries; {rows} rows need "
                    f"{rows + 1}")
    if indices.size != nnz:
        _fail(path, f"{name + '.indices'!r} has {indices.size} entries but "
                    f"{name + '.data'!r} has {nnz}")
    if indptr[0] != 0 or indptr[-1] != nnz:
        _fail(path, f"{name + '.indptr'!r} must run from 0 to nnz = {nnz}, got "
                    f"{int(indptr[0])} ... {int(indptr[-1])}")
    steps = np.diff(indptr)
    if (steps < 0).any():
        k = int(np.flatnonzero(steps < 0)[0])
        _fail(path, f"{name + '.indptr'!r} decreases at row {k}")
    if nnz and (int(indices.min()) < 0 or int(indices.max()) >= cols):
        bad = int(np.flatnonzero((indices < 0) | (indices >= cols))[0])
        _fail(path, f"{name + '.indices'!r}[{bad}] = {int(indices[bad])} is outside the "
                    f"{cols} columns")
    increasing = np.diff(indices) > 0
    ends = indptr[1:-1]
    increasing[ends[(ends > 0) & (ends < nnz)] - 1] = True  # a new row may start lower
    if not increasing.all():
        k = int(np.flatnonzero(~increasing)[0]) + 1
        row = int(np.searchsorted(indptr, k, side="right") - 1)
        _fail(path, f"{name + '.indices'!r} are not strictly increasing in row {row} (not "
                    f"canonical CSR: unsorted or duplicate entries)")
    finite = np.isfinite(data)
    if not finite.all():
        k = int(np.flatnonzero(~finite)[0])
        _fail(path, f"{name + '.data'!r} holds {int((~finite).sum())} non-finite entries "
                    f"(first: entry {k} = {data[k]!r})")
    if digest != matrix_digest(data, indices, indptr, shape):
        _fail(path, f"the arrays of {name!r} do not match the digest saved with them (the file "
                    f"was changed after it was written)")
    index = np.int32 if max(nnz, cols) < 2**31 - 1 else np.int64
    m = sparse.csr_array((data, indices.astype(index, copy=False), indptr.astype(index,
                          copy=False)), shape=want, copy=False)
    m.has_canonical_format = True
    for a in (m.indices, m.indptr):
        a.flags.writeable = False
    return m


def _load_into(ops, fh, path: Path) -> tuple[str, ...]:
    """:func:`load_operators` on an open file."""
    z = np.load(fh, allow_pickle=False)
    if not isinstance(z, np.lib.npyio.NpzFile):
        _fail(path, "is a single .npy array, not a saved-operator .npz file", foreign=True)
    with z:
        if "fingerprint" not in z.files:
            _fail(path, "not a saved-operator file (it has no fingerprint)", foreign=True)
        try:
            saved = json.loads(str(z["fingerprint"]))
        except ValueError as exc:
            _fail(path, f"the fingerprint is not valid JSON ({exc})", foreign=True)
        if not isinstance(saved, dict):
            _fail(path, "the fingerprint is not a table of parameters", foreign=True)
        digests = saved.pop("matrices", None)
        now = fingerprint(ops)
        changed = sorted(k for k in set(now) | set(saved) if now.get(k) != saved.get(k))
        if changed:
            log.info("saved operators at %s are stale (changed: %s); not loaded", path,
                     ", ".join(f"{k}: {saved.get(k)!r} -> {now.get(k)!r}" for k in changed))
            return ()
        names = _read(z, "names", path)
        if names.dtype.kind != "U" or names.ndim != 1:
            _fail(path, f"'names' must be a 1-D array of operator names, got dtype "
                        f"{names.dtype}")
        names = names.tolist()
        unknown = [n for n in names if n not in OPERATOR_NAMES]
        if unknown or len(set(names)) != len(names):
            _fail(path, f"'names' must list distinct operators of {list(OPERATOR_NAMES)}, got "
                        f"{names}")
        if not isinstance(digests, dict) or set(digests) != set(names):
            _fail(path, "the fingerprint has no digest for every saved matrix")
        loaded = {name: _matrix(z, name, ops, ops.dtype, digests[name], path) for name in names}
    loaded = _check_against_geometry(ops, loaded, path)
    ops.adopt(loaded)
    log.info("loaded %s from %s", ", ".join(loaded), path)
    return tuple(loaded)


def _expected_structure(pattern, name: str, dim: int) -> sparse.csr_array:
    """The sparsity of operator ``name`` on ``pattern``: its blocks, component-major."""
    one = sparse.csr_array((np.ones(pattern.nnz, dtype=np.int8), pattern.indices,
                            pattern.indptr), shape=pattern.shape)
    mask = get_operator(name).present(dim)
    if mask.shape == (1, 1):
        return one
    return sparse.block_array([[one if m else None for m in row] for row in mask],
                              format="csr")


def _first_difference(want: sparse.csr_array, got: sparse.csr_array) -> int:
    """The first row whose columns differ."""
    counts = np.diff(want.indptr) != np.diff(got.indptr)
    if counts.any():
        return int(np.argmax(counts))
    k = int(np.argmax(want.indices != got.indices))
    return int(np.searchsorted(want.indptr, k, side="right") - 1)


def _rows_of(pattern, rows: np.ndarray):
    """The pattern of a few rows (a Python loop over at most ``SAMPLED_ROWS + 2`` rows)."""
    from ..neighbours import NeighbourPattern

    ip = pattern.indptr
    pieces = [pattern.indices[ip[r]:ip[r + 1]] for r in rows]
    counts = np.array([len(c) for c in pieces], dtype=ip.dtype)
    indptr = np.r_[ip.dtype.type(0), np.cumsum(counts, dtype=ip.dtype)]
    selfp = (pattern.self_positions[rows] - ip[rows] + indptr[:-1]).astype(
        pattern.self_positions.dtype)
    return NeighbourPattern(indptr, np.concatenate(pieces), pattern.targets[rows], selfp,
                            pattern.n_columns, pattern.radius, pattern.method)


def _check_against_geometry(ops, loaded: dict, path) -> dict:
    """Check the loaded matrices against what the particles give, before any is used.

    * The pattern: the neighbour search is run anew (it costs about a fifth of an
      assembly: ``benchmarks/bench_guards.py``, cheaper than checking each stored pair's
      distance), and every matrix's columns must be the operator's blocks on it: so
      each target's row has its diagonal at the search's self position, the sizes
      agree and no pair is missing or added.
    * The Laplacian's rows sum to 0 (to ``ROW_SUM_TOLERANCE`` of their absolute sums).
    * ``SAMPLED_ROWS`` rows (and the first and last) of every matrix are assembled
      anew for those targets alone and must match (to ``SAMPLE_TOLERANCE``).

    Returns the matrices, the single-block ones on the pattern's index arrays.
    """
    from ..operators import Operators

    pattern = ops.pattern
    out = {}
    for name, mat in loaded.items():
        want = _expected_structure(pattern, name, ops.dim)
        if not (np.array_equal(want.indptr, mat.indptr)
                and np.array_equal(want.indices, mat.indices)):
            row = _first_difference(want, mat)
            m = ops.n_targets
            target = int(ops.targets[row % m])
            cols = mat.indices[mat.indptr[row]:mat.indptr[row + 1]]
            diag = "" if row >= m or target in cols else f", and not its diagonal ({target})"
            _fail(path, f"{name!r} row {row} (target {target}) holds {cols.size} entries where "
                        f"the particles give {int(want.indptr[row + 1] - want.indptr[row])}"
                        f"{diag}: its pattern is not the one of these particles")
        if get_operator(name).present(ops.dim).shape == (1, 1):
            mat = sparse.csr_array((mat.data, pattern.indices, pattern.indptr),
                                   shape=mat.shape, copy=False)
            mat.has_canonical_format = True
        out[name] = mat
    for name, mat in out.items():
        if get_operator(name).order != 2:  # second derivatives: difference form by construction
            continue
        sums = np.abs(mat.sum(axis=1))
        scale = abs(mat).sum(axis=1)
        bad = sums > ROW_SUM_TOLERANCE * scale
        if bad.any():
            k = int(np.argmax(bad))
            _fail(path, f"{name!r} row {k} (target {int(ops.targets[k])}) sums to "
                        f"{float(mat.sum(axis=1)[k]):.3g}, {float(sums[k] / scale[k]):.2g} of "
                        f"its absolute sum: a Laplacian annihilates constants")
    m = ops.n_targets
    rng = np.random.default_rng()  # unseeded: a file cannot be edited around the sample
    rows = np.unique(np.r_[0, m - 1, rng.integers(0, m, min(SAMPLED_ROWS, m))])
    sub = Operators(ops.particles.points, ops.particles.volumes, h=ops.h, delta=ops.delta,
                    coords=ops.coords.name, kernel=ops.kernel.name, correction=ops.correction,
                    targets=ops.targets[rows], dtype=ops.dtype,
                    pattern=_rows_of(pattern, rows))  # no second search
    fresh = sub.assemble(*out)
    for name, mat in out.items():
        blocks = mat.shape[0] // m
        picked = np.concatenate([b * m + rows for b in range(blocks)])
        got, new = mat[picked], fresh[name]  # the same columns (the pattern was checked)
        scale = np.repeat(abs(new).sum(axis=1), np.diff(new.indptr)) + np.finfo(float).tiny
        diff = np.abs(got.data - new.data) / scale
        if not (np.array_equal(got.indices, new.indices) and (diff <= SAMPLE_TOLERANCE).all()):
            k = int(np.argmax(diff)) if got.indices.size == new.indices.size else 0
            i = int(np.searchsorted(new.indptr, k, side="right") - 1)
            row = int(picked[i])
            _fail(path, f"{name!r} row {row} (target {int(ops.targets[row % m])}) differs from "
                        f"what the particles give: column {int(new.indices[k])} holds "
                        f"{float(got.data[k]):.6g}, assembled {float(new.data[k]):.6g} (the "
                        f"values were changed)")
    return out
