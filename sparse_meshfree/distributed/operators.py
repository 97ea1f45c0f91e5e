"""The operators of a particle set spread over MPI ranks, as PETSc MPIAIJ matrices.

:class:`DistributedOperators` is :class:`~sparse_meshfree.operators.Operators`
under ``mpiexec -n P``: every rank passes its own particles (any split), the
particles are repartitioned in space (:mod:`.partition`), each rank receives
the halo of particles within the support radius of its targets
(:mod:`.exchange`), assembles its own targets' rows with an ordinary
``Operators`` on its own and halo particles (the serial code path), and hands
the rows to PETSc (:mod:`.matrices`).

Numberings
----------
* **serial**: the concatenation of every rank's input particles in rank order
  (columns), and of every rank's targets in rank order (rows). A serial
  ``Operators`` of all particles with those targets gives the same matrices
  (:meth:`DistributedOperators.gather` shows it).
* **distributed**: after the repartition rank ``q`` owns a contiguous range of
  particles, ``[p_q, p_q + n_q)``, and of targets, ``[t_q, t_q + m_q)``, each in
  serial order within the rank. ``points``, ``serial_index``, ``target_points``
  and ``serial_rows`` describe them.

Vector layouts (PETSc ``Vec``, ``Mat.createVecs()``): a scalar field on the
particles is the owned values in particle order (global size ``N``); on the
targets, the owned targets' values in target order (size ``M``). A field with
``k`` components (gradient, curl outputs; divergence, curl inputs) is
**interleaved**, entry ``k p + a`` for component ``a`` of particle ``p`` (block
size ``k``: ``V.ravel()`` of the owned ``(n_q, k)`` block), unlike the serial
matrices' component-major stacking; :meth:`gather` returns the serial order.
"""

from __future__ import annotations

import logging
import time

import numpy as np
from scipy import sparse

from ..coordinates import get_coordinate_system
from ..kernels import get_kernel
from ..operators import Operators
from ..registry import get_operator
from ..solvers.boundary import BOUNDARY_DELTA_FACTOR
from ..solvers.petsc import mpi_module as mpi
from ..solvers.petsc import petsc_module as petsc
from ..validation import as_float_array, positive_scalar, spacing
from .exchange import Halo, alltoall, collective, gather_records
from .matrices import BlockPattern, Layout
from .partition import bisection_owners

__all__ = ["DistributedOperators"]

log = logging.getLogger(__name__)


def _record_dtype(d: int) -> np.dtype:
    """A particle on the move: coordinates, volume, spacing, outward normal (zero inside),
    serial index and serial row (-1: none)."""
    return np.dtype([("x", np.float64, (d,)), ("b", np.float64), ("h", np.float64),
                     ("n", np.float64, (d,)), ("id", np.int64), ("row", np.int64),
                     ("p", np.int64), ("t", np.int64)])


def _check_lam(lam: np.ndarray, allow_negative: bool) -> None:
    """``ValueError`` naming the first negative entry of a rank's owned ``lam``."""
    if not allow_negative and lam.size and float(lam.min()) < 0.0:
        k = int(np.argmax(lam < 0))
        raise ValueError(f"lam[{k}] = {float(lam[k])!r} (owned particle {k} of this rank) is "
                         f"negative: a conductivity is >= 0; pass allow_negative=True to mean it")


def _nothing(*args, **kwargs):
    """What a rank without targets computes locally: nothing (it still joins the collectives)."""
    return None


def _local_targets(targets, n: int) -> np.ndarray:
    """Indices of this rank's targets (may be empty); no duplicates."""
    if targets is None:
        return np.arange(n, dtype=np.int64)
    a = np.asarray(targets)
    if a.dtype == bool:
        if a.shape != (n,):
            raise ValueError(f"targets as a boolean mask must have shape ({n},), got {a.shape}")
        return np.flatnonzero(a).astype(np.int64)
    if a.size == 0:
        return np.zeros(0, dtype=np.int64)
    if not np.issubdtype(a.dtype, np.integer) or a.ndim != 1:
        raise TypeError(f"targets must be a 1-D array of integer indices or a boolean mask, "
                        f"got dtype {a.dtype} shape {a.shape}")
    idx = a.astype(np.int64)
    if idx.min() < -n or idx.max() >= n:
        bad = idx[(idx < -n) | (idx >= n)][0]
        raise ValueError(f"targets holds index {bad}, outside [0, {n}) for this rank's {n} "
                         f"particles")
    idx = np.where(idx < 0, idx + n, idx)
    if len(np.unique(idx)) != len(idx):
        raise ValueError("targets holds a particle twice; the distributed operators have one "
                         "row per target particle")
    return idx


def _exscan(comm, MPI, value: int) -> tuple[int, int]:
    """(sum over lower ranks, sum over all ranks) of ``value``."""
    below = comm.exscan(int(value), op=MPI.SUM)
    return (0 if comm.rank == 0 or below is None else int(below),
            int(comm.allreduce(int(value), op=MPI.SUM)))


class DistributedOperators:
    """Meshfree operators of a particle set spread over MPI ranks, as PETSc matrices.

    Collective: every rank of ``comm`` constructs it with its own particles and
    the same parameters, and calls the same methods in the same order.

    Parameters
    ----------
    points : (n, d) float array
        This rank's particles (any split of the whole set; ``n`` may be 0).
    volumes : (n,) float array or float
        Their volumes ``b_j > 0`` (estimators that need every particle, ``None``
        or ``"voronoi"``, are not available here).
    h, delta : float
        Spacing and support factor, as in :class:`~sparse_meshfree.operators.Operators`.
    coords : str, optional
        ``"cartesian"``, ``"cylindrical"`` or ``"spherical"``.
    kernel : str or Kernel, optional
    correction : int, None or Correction, optional
        As in :class:`~sparse_meshfree.operators.Operators` (0: the paper's Shepard).
    targets : (m,) int array or (n,) bool array, optional
        This rank's target particles (rows), indices into ``points``; default all.
        The rows of the whole matrix are every rank's targets in rank order.
    comm : mpi4py.MPI.Intracomm or petsc4py.PETSc.Comm, optional
        Default ``MPI.COMM_WORLD``.
    search : {"auto", "lattice", "cells", "kdtree"}, optional
        Neighbour search of each rank's local set (every one gives the same pattern).
    normals : (n, d) float array, optional
        Outward unit normals of this rank's boundary particles, zero elsewhere (a fill's
        ``Particles.normals``): the flux and Robin rules of :meth:`column_map` take them
        (a particle with a nonzero normal counts as a boundary particle there).
    boundary_delta : float, optional
        Support factor of the flux and Robin rows' gradient (default, when ``normals``
        are given: ``delta * BOUNDARY_DELTA_FACTOR``, the serial default). The halo is
        sized for the larger of ``delta`` and ``boundary_delta``.

    Attributes
    ----------
    local : Operators or None
        This rank's ``Operators`` (own targets as rows, own and halo particles as
        columns), None on a rank that owns no target.
    timings : dict of str to float
        Seconds spent on this rank in ``"partition"``, ``"halo"``, and per operator
        ``"assemble"`` (the local ``Operators``) and ``"petsc"`` (building the Mat).

    Examples
    --------
    Under ``mpiexec -n 2``, each rank passing half of a 1D lattice (not run as a
    doctest: it needs petsc4py)::

        import numpy as np
        from mpi4py import MPI
        from sparse_meshfree import lattice
        from sparse_meshfree.distributed import DistributedOperators

        p = lattice([0.0], [1.0], 0.01, ghost_layers=2)
        mine = np.array_split(np.arange(p.n), MPI.COMM_WORLD.size)[MPI.COMM_WORLD.rank]
        ops = DistributedOperators(p.points[mine], p.volumes[mine], h=0.01, delta=1.0,
                                   targets=p.interior[mine])
        L = ops.laplacian()                      # PETSc.Mat of global size (100, 104)
        x2 = ops.vector(ops.points[:, 0] ** 2)   # x^2 at the owned particles
        y = L.createVecLeft()
        L.mult(x2, y)                            # 2 at every target
        L_serial = ops.gather(L)                 # csr_array on rank 0, None elsewhere
    """

    def __init__(self, points, volumes, *, h, delta, coords="cartesian", kernel="cubic_spline",
                 correction=0, targets=None, comm=None, search="auto", normals=None,
                 boundary_delta=None):
        MPI = mpi()
        PETSc = petsc()
        if comm is None:
            comm = MPI.COMM_WORLD
        elif isinstance(comm, PETSc.Comm):
            comm = comm.tompi4py()
        self.comm = comm
        self.petsc_comm = PETSc.Comm(comm)
        self.timings: dict[str, float] = {}
        t0 = time.perf_counter()
        pts, vol, tg, nrm = collective(comm, "checking the arguments", self._check_input,
                                        points, volumes, h, delta, coords, kernel, targets,
                                        normals, boundary_delta)
        has_normals = comm.allreduce(int(normals is not None), op=MPI.MAX) > 0
        per_particle = np.ndim(h) > 0
        mine = (pts.shape[1], "per particle" if per_particle else float(h), float(delta),
                get_coordinate_system(coords).name, get_kernel(kernel).name, repr(correction),
                None if boundary_delta is None else float(boundary_delta))
        others = comm.allgather(mine)
        if any(o != mine for o in others):
            raise ValueError(f"every rank must pass the same dimension, h, delta, coords, kernel "
                             f"and correction; got {sorted(set(others))}")
        self.delta = float(delta)
        #: Support factor of the flux and Robin rows (None: no normals, no such rows).
        self.boundary_delta = float(boundary_delta) if boundary_delta is not None else (
            self.delta * BOUNDARY_DELTA_FACTOR if has_normals else None)
        # a per-particle h travels with its particle; the halo takes the largest support
        # (a superset of every row's gather support: the local rows search their own)
        self.h = np.asarray(h, dtype=np.float64) if per_particle else float(h)
        h_max = comm.allreduce(float(np.max(self.h, initial=0.0)), op=MPI.MAX)
        self.coords_name = get_coordinate_system(coords).name
        self.kernel = get_kernel(kernel)
        self.radius = self.kernel.radius * max(self.delta, self.boundary_delta or 0.0) * h_max
        self.dim = pts.shape[1]
        n_in, m_in = len(pts), len(tg)
        self._input_offset, self.n_particles = _exscan(comm, MPI, n_in)
        row_offset, self.n_targets = _exscan(comm, MPI, m_in)
        if self.n_targets == 0:
            raise ValueError("no rank passed a target particle (targets select no particle)")
        self.n_input = n_in
        row = np.full(n_in, -1, dtype=np.int64)
        row[tg] = row_offset + np.arange(m_in)
        records = np.zeros(n_in, dtype=_record_dtype(self.dim))
        records["x"], records["b"], records["h"] = pts, vol, self.h
        if nrm is not None:
            records["n"] = nrm
        records["id"] = self._input_offset + np.arange(n_in)
        records["row"] = row
        # -- repartition: recursive coordinate bisection balanced by targets
        self._dest = bisection_owners(comm, pts, (row >= 0).astype(float), records["id"])
        owned, sources = alltoall(comm, records, self._dest)
        order = np.argsort(owned["id"], kind="stable")
        owned, self._from_rank = owned[order], sources[order]
        self._recv_order = order
        self.particle_start, _ = _exscan(comm, MPI, len(owned))
        owned["p"] = self.particle_start + np.arange(len(owned))
        is_target = owned["row"] >= 0
        target_order = np.flatnonzero(is_target)[np.argsort(owned["row"][is_target],
                                                            kind="stable")]
        self.target_start, _ = _exscan(comm, MPI, len(target_order))
        owned["t"] = -1
        owned["t"][target_order] = self.target_start + np.arange(len(target_order))
        self.timings["partition"] = time.perf_counter() - t0
        # -- halo: particles within the support radius of this rank's targets
        t0 = time.perf_counter()
        local, self.halo = self._exchange_halo(owned, target_order)
        self.timings["halo"] = time.perf_counter() - t0
        self._owned = owned
        self._target_owned = target_order  # owned position of each owned target, in row order
        self._local_records = local
        self._local_targets = np.searchsorted(local["id"], owned["id"][target_order])
        # this rank's rows: the serial assembler on its own and halo particles
        self.local: Operators | None = collective(
            comm, "building the local operators", Operators if len(target_order) else _nothing,
            local["x"], local["b"], h=local["h"] if per_particle else self.h, delta=self.delta,
            coords=coords, kernel=kernel,
            correction=correction, targets=self._local_targets, search=search)
        self._patterns: dict[Layout, BlockPattern] = {}
        self._mats: dict[str, object] = {}
        log.info("rank %d: %d particles owned, %d targets, %d halo", comm.rank, len(owned),
                 len(target_order), len(local) - len(owned))

    # -- construction -------------------------------------------------------
    @staticmethod
    def _check_input(points, volumes, h, delta, coords, kernel, targets, normals,
                     boundary_delta):
        spacing("h", h, len(np.asarray(points)))
        positive_scalar("delta", delta)
        if boundary_delta is not None:
            positive_scalar("boundary_delta", boundary_delta)
        cs = get_coordinate_system(coords)
        get_kernel(kernel)
        if isinstance(volumes, str) or volumes is None:
            raise ValueError(f"volumes={volumes!r}: the distributed operators need the volumes "
                             f"(an array or a number); estimate them where every particle is "
                             f"known, or use sparse_meshfree.estimate_volumes on a serial set")
        pts = np.asarray(points)
        if pts.ndim == 2 and pts.shape[0] == 0:
            pts = np.zeros((0, pts.shape[1]))
        else:
            pts = as_float_array("points", points, ndim=2)
        n, d = pts.shape
        cs.check_dim(d)
        if np.ndim(volumes) == 0:
            vol = np.full(n, positive_scalar("volumes", volumes))
        else:
            vol = as_float_array("volumes", volumes, ndim=1, shape=(n,)) if n else \
                np.zeros(0)
        if (vol <= 0).any():
            k = int(np.flatnonzero(vol <= 0)[0])
            raise ValueError(f"volumes must be > 0, got volumes[{k}] = {float(vol[k])!r}")
        nrm = None
        if normals is not None:
            nrm = as_float_array("normals", normals, ndim=2, shape=(n, d)) if n else \
                np.zeros((0, d))
        return pts, vol, _local_targets(targets, n), nrm

    def _exchange_halo(self, owned, target_order):
        """The local set (own and halo particles, serial order) and its :class:`Halo` plan."""
        comm, d, radius = self.comm, self.dim, self.radius
        tx = owned["x"][target_order]
        box = np.full((2, d), np.nan)
        if len(tx):
            box = np.stack([tx.min(axis=0) - radius, tx.max(axis=0) + radius])
        boxes = np.array(comm.allgather(box))  # (P, 2, d)
        # candidates: owned particles inside another rank's box of targets + support radius
        dest, picked = [], []
        for q in range(comm.size):
            if q == comm.rank or np.isnan(boxes[q]).any():
                continue
            inside = np.flatnonzero(((owned["x"] >= boxes[q, 0]) &
                                     (owned["x"] <= boxes[q, 1])).all(axis=1))
            dest.append(np.full(len(inside), q))
            picked.append(inside)
        dest = np.concatenate(dest) if dest else np.zeros(0, dtype=np.int64)
        picked = np.concatenate(picked) if picked else np.zeros(0, dtype=np.int64)
        cand, src = alltoall(comm, owned[picked], dest)
        # keep those within the support radius of one of this rank's targets
        keep = np.zeros(len(cand), dtype=bool)
        if len(cand) and len(tx):
            from scipy.spatial import cKDTree
            # only targets within the radius of the candidates' box can keep one: a tree of
            # those (a slab's cut layer), not of every target of the rank
            lo, hi = cand["x"].min(axis=0) - radius, cand["x"].max(axis=0) + radius
            near = tx[((tx >= lo) & (tx <= hi)).all(axis=1)]
            if len(near):
                dist, _ = cKDTree(near).query(cand["x"], k=1, distance_upper_bound=radius)
                keep = np.isfinite(dist)
        # tell the senders which of theirs were kept (the plan of later halo updates)
        flags = np.zeros(len(cand), dtype=[("keep", np.int8)])
        flags["keep"] = keep
        back, _ = alltoall(comm, flags, src)
        kept_sent = back["keep"].astype(bool)
        # picked was sent grouped by destination in stable order: the same order comes back
        send_order = np.argsort(dest, kind="stable")
        sent_dest, sent_pos = dest[send_order][kept_sent], picked[send_order][kept_sent]
        halo = cand[keep]
        halo_src = src[keep]
        local = np.concatenate([owned, halo])
        order = np.argsort(local["id"], kind="stable")
        local = local[order]
        where = np.empty(len(order), dtype=np.int64)
        where[order] = np.arange(len(order))
        send_ranks, send_counts = np.unique(sent_dest, return_counts=True)
        recv_ranks, recv_counts = np.unique(halo_src, return_counts=True)
        plan = Halo(comm, send_ranks, send_counts, sent_pos, recv_ranks, recv_counts,
                    where[len(owned):], where[:len(owned)], len(local))
        return local, plan

    # -- numberings -----------------------------------------------------------
    @property
    def n_owned(self) -> int:
        """Particles this rank owns after the repartition."""
        return len(self._owned)

    @property
    def n_owned_targets(self) -> int:
        """Targets (rows) this rank owns."""
        return len(self._target_owned)

    @property
    def n_halo(self) -> int:
        """Halo particles (owned elsewhere) in this rank's local set."""
        return len(self._local_records) - len(self._owned)

    @property
    def points(self) -> np.ndarray:
        """(n_owned, d) float array: the owned particles, in the distributed particle order."""
        return self._owned["x"]

    @property
    def volumes(self) -> np.ndarray:
        """(n_owned,) float array: their volumes."""
        return self._owned["b"]

    @property
    def serial_index(self) -> np.ndarray:
        """(n_owned,) int array: the serial (input) index of each owned particle."""
        return self._owned["id"]

    @property
    def target_points(self) -> np.ndarray:
        """(n_owned_targets, d) float array: the owned targets, in row order."""
        return self._owned["x"][self._target_owned]

    @property
    def target_particles(self) -> np.ndarray:
        """(n_owned_targets,) int array: position of each owned target among the owned particles."""
        return self._target_owned

    @property
    def serial_rows(self) -> np.ndarray:
        """(n_owned_targets,) int array: the serial row of each owned target."""
        return self._owned["row"][self._target_owned]

    @property
    def particle_range(self) -> tuple[int, int]:
        """This rank's particles ``[start, stop)`` in the distributed particle numbering."""
        return self.particle_start, self.particle_start + self.n_owned

    @property
    def target_range(self) -> tuple[int, int]:
        """This rank's targets ``[start, stop)`` in the distributed row numbering."""
        return self.target_start, self.target_start + self.n_owned_targets

    # -- moving fields --------------------------------------------------------
    def redistribute(self, values) -> np.ndarray:
        """Values at this rank's input particles -> values at its owned particles (collective).

        Parameters
        ----------
        values : (n,) or (n, k) float array
            One row per input particle of this rank, in input order.

        Returns
        -------
        (n_owned,) or (n_owned, k) float array
            In the distributed particle order (see :attr:`points`).
        """
        values = np.asarray(values, dtype=np.float64)
        if values.shape[:1] != (self.n_input,):
            raise ValueError(f"values must have {self.n_input} rows, one per input particle of "
                             f"this rank, got shape {values.shape}")
        rec = np.zeros(self.n_input, dtype=[("v", np.float64, values.shape[1:])])
        rec["v"] = values
        got, _ = alltoall(self.comm, rec, self._dest)
        return got["v"][self._recv_order]

    def to_input(self, values) -> np.ndarray:
        """Values at the owned particles -> values at this rank's input particles (collective).

        Parameters
        ----------
        values : (n_owned,) or (n_owned, k) float array, or petsc4py.PETSc.Vec
            In the distributed particle order (a Vec of the particle layout:
            its local part, reshaped to ``(n_owned, k)`` for ``k`` components).

        Returns
        -------
        (n,) or (n, k) float array
            In this rank's input order.
        """
        values = self._owned_array(values, self.n_owned, "values")
        rec = np.zeros(self.n_owned, dtype=[("v", np.float64, values.shape[1:]),
                                            ("id", np.int64)])
        rec["v"], rec["id"] = values, self._owned["id"]
        got, _ = alltoall(self.comm, rec, self._from_rank)
        out = np.empty((self.n_input, *values.shape[1:]))
        out[got["id"] - self._input_offset] = got["v"]
        return out

    def _owned_array(self, values, n: int, name: str) -> np.ndarray:
        PETSc = petsc()
        if isinstance(values, PETSc.Vec):
            a = values.getArray(readonly=True)
            bs = values.getBlockSize()
            return np.array(a).reshape(n, bs) if bs > 1 else np.array(a)
        a = np.asarray(values, dtype=np.float64)
        if a.shape[:1] != (n,):
            raise ValueError(f"{name} must have {n} rows (this rank's owned entities), got "
                             f"shape {a.shape}")
        return a

    def vector(self, values, *, kind: str = "particles"):
        """A PETSc Vec of a field given at the owned particles (or owned targets).

        Parameters
        ----------
        values : (n_owned,) or (n_owned, k) float array
            In the distributed order; ``kind="targets"``: ``(n_owned_targets,)`` or
            ``(n_owned_targets, k)`` in row order.
        kind : {"particles", "targets"}, optional

        Returns
        -------
        petsc4py.PETSc.Vec
            Interleaved for ``k > 1`` components (block size ``k``).
        """
        PETSc = petsc()
        if kind not in ("particles", "targets"):
            raise ValueError(f"kind must be 'particles' or 'targets', got {kind!r}")
        n, total = (self.n_owned, self.n_particles) if kind == "particles" else \
            (self.n_owned_targets, self.n_targets)
        a = self._owned_array(values, n, "values")
        k = int(np.prod(a.shape[1:], dtype=np.int64))
        vec = PETSc.Vec().createMPI((k * n, k * total), bsize=k, comm=self.petsc_comm)
        vec.setArray(np.ascontiguousarray(a, dtype=PETSc.ScalarType).ravel())
        vec.setAttr("sparse_meshfree.layout", (kind, k))
        return vec

    # -- assembly ---------------------------------------------------------------
    def _layout(self, name: str) -> Layout:
        rows, cols, _ = get_operator(name).blocks(self.dim)
        return Layout(rows, cols, "particles")

    def _block_pattern(self, layout: Layout, local: sparse.csr_array | None) -> BlockPattern:
        if layout not in self._patterns:
            if local is None:  # no target on this rank: an empty block
                indptr = np.zeros(1, dtype=np.int64)
                indices = np.zeros(0, dtype=np.int64)
            else:
                indptr, indices = local.indptr, local.indices
            self._patterns[layout] = BlockPattern(
                indptr, indices, layout, self._local_records["p"], self.target_range,
                self.particle_range, (self.n_targets, self.n_particles), self.petsc_comm,
                sorted_rows=True if local is None else bool(local.has_sorted_indices))
        return self._patterns[layout]

    def assemble(self, *names: str) -> dict:
        """Several operators in one local pass (one kernel evaluation per pair); collective.

        Parameters
        ----------
        *names : str
            Any of ``"interpolation", "gradient", "curl", "divergence",
            "laplacian", "dissipation"`` (the last gives the Laplacian, its
            lambda-independent piece, as :meth:`Operators.assemble` does).

        Returns
        -------
        dict of str to petsc4py.PETSc.Mat
            Cached: a second call returns the same matrices (do not change them in
            place; ``mat.copy()`` first).
        """
        keys = self._keys(names)
        wanted = [k for k in dict.fromkeys(keys) if k not in self._mats]
        if wanted:
            built = self._assemble_local(wanted)
            t0 = time.perf_counter()
            for key in wanted:
                local = built.get(key)
                block = self._block_pattern(self._layout(key), local)
                # the local operators' cached entries, which nothing changes: no copy
                self._mats[key] = block.create(np.zeros(0) if local is None else local.data,
                                               copy=False)
            self.timings["petsc"] = self.timings.get("petsc", 0.0) + time.perf_counter() - t0
        return {name: self._mats[key] for name, key in zip(names, keys, strict=True)}

    def _keys(self, names) -> list[str]:
        """The matrix each name is assembled as (the dissipation: the Laplacian)."""
        specs = [get_operator(name) for name in names]
        for spec in specs:
            spec.check_dim(self.dim)
        return [spec.piece or spec.name for spec in specs]

    def _assemble_local(self, keys) -> dict:
        """The local Operators' matrices ``keys`` (one pass; collective error handling)."""
        t0 = time.perf_counter()
        built = collective(self.comm, "assembling " + ", ".join(keys),
                           _nothing if self.local is None else self.local.assemble,
                           *keys) or {}
        self.timings["assemble"] = self.timings.get("assemble", 0.0) + time.perf_counter() - t0
        return built

    def interpolation(self):
        """Eq. 4 as a PETSc matrix.

        Returns
        -------
        (M, N) petsc4py.PETSc.Mat
        """
        return self.assemble("interpolation")["interpolation"]

    def gradient(self):
        """Eq. 5 as a PETSc matrix.

        Returns
        -------
        (d*M, N) petsc4py.PETSc.Mat
            Rows interleaved: row ``d t + a`` is ``d f / d xi_a`` at target ``t``.
        """
        return self.assemble("gradient")["gradient"]

    def curl(self):
        """Eq. 6 as a PETSc matrix (d = 2 or 3).

        Returns
        -------
        (c*M, d*N) petsc4py.PETSc.Mat
            ``c = 1`` in 2D, 3 in 3D; rows and columns interleaved by component.
        """
        return self.assemble("curl")["curl"]

    def divergence(self):
        """Eq. 7 (with the metric factors of Eq. 11) as a PETSc matrix.

        Returns
        -------
        (M, d*N) petsc4py.PETSc.Mat
            Columns interleaved: column ``d p + b`` is component ``b`` at particle ``p``.
        """
        return self.assemble("divergence")["divergence"]

    def laplacian(self):
        """Eq. 8 as a PETSc matrix.

        Returns
        -------
        (M, N) petsc4py.PETSc.Mat
        """
        return self.assemble("laplacian")["laplacian"]

    def dissipation(self, lam, *, out=None, allow_negative=False):
        """Eq. 9, ``div(lambda grad phi)``, for one ``lambda``, as a PETSc matrix (collective).

        One halo update of ``lam`` (owned values to the halo copies), then the
        one-pass product of :meth:`Operators.dissipation` on this rank's rows
        (no neighbour search, no kernel evaluation; the Laplacian is assembled on
        the first call), then the entries are written into the matrix.

        Parameters
        ----------
        lam : float, (n_owned,) float array or petsc4py.PETSc.Vec
            Conductivity at the owned particles (distributed particle order), or a
            Vec of the particle layout.
        out : petsc4py.PETSc.Mat, optional
            A matrix returned by an earlier ``dissipation`` call of this object:
            overwritten in place (the same pattern, so no allocation) and returned.
        allow_negative : bool, optional
            Accept negative entries of ``lam``; by default the first one (its index in
            the owned values of its rank) is a ``ValueError`` on every rank.

        Returns
        -------
        (M, N) petsc4py.PETSc.Mat
        """
        local = self.local_block("dissipation", lam=lam, allow_negative=allow_negative)
        data = np.zeros(0) if local is None else local.data
        block = self._block_pattern(self._layout("laplacian"), local)  # the Laplacian's
        if out is not None:
            if out.getAttr("sparse_meshfree.dissipation") != id(self):
                raise ValueError("out must be a matrix returned by this object's dissipation()")
            return block.fill(out, data)
        mat = block.create(data)
        mat.setAttr("sparse_meshfree.dissipation", id(self))
        return mat

    def apply(self, name: str, field, lam=None, *, allow_negative=False):
        """Operator ``name`` applied to a field at the owned particles (collective).

        Parameters
        ----------
        name : str
        field : (n_owned,) or (n_owned, d) float array
            Scalar or vector field in the distributed particle order.
        lam : float, (n_owned,) float array or petsc4py.PETSc.Vec, optional
            The dissipation's lambda.
        allow_negative : bool, optional
            As for :meth:`dissipation`.

        Returns
        -------
        petsc4py.PETSc.Vec
            The target layout, with the operator's components interleaved
            (:meth:`gather_vector` gives ``(M,)`` or ``(M, c)`` in serial order).
        """
        spec = get_operator(name)
        field = self._owned_array(field, self.n_owned, "field")
        want = (self.n_owned,) if spec.input_rank == 0 else (self.n_owned, self.dim)
        if field.shape != want:
            raise ValueError(f"the {name} acts on a field of shape {want} here, got "
                             f"{field.shape}")
        mat = self.dissipation(lam, allow_negative=allow_negative) if spec.parameter else \
            self.assemble(name)[name]
        x = self.vector(field)
        y = mat.createVecLeft()
        mat.mult(x, y)
        y.setAttr("sparse_meshfree.layout", ("targets", spec.components(self.dim)))
        x.destroy()
        if spec.parameter:
            mat.destroy()
        return y

    def local_block(self, name: str, *, lam=None,
                    allow_negative=False) -> sparse.csr_array | None:
        """This rank's rows of operator ``name`` as the local ``Operators`` returns them.

        Collective (the dissipation updates the halo of ``lam``). Rows are the owned
        targets (component-major), columns the local particles (own and halo, in
        serial order); None on a rank without targets.

        Parameters
        ----------
        name : str
        lam : float, (n_owned,) float array or petsc4py.PETSc.Vec, optional
            The dissipation's lambda at the owned particles.
        allow_negative : bool, optional
            As for :meth:`Operators.dissipation`: a negative entry is otherwise a
            ``ValueError`` (on every rank) naming the first one.

        Returns
        -------
        csr_array or None
        """
        key = self._keys([name])[0]
        block = self._assemble_local([key]).get(key)
        if get_operator(name).parameter is None:
            return block
        if lam is None:
            raise ValueError("the dissipation needs lam")
        if np.ndim(lam) == 0 and not isinstance(lam, (str, bytes, petsc().Vec)):
            lam = np.full(self.n_owned, float(lam))
        owned = self._owned_array(lam, self.n_owned, "lam")
        collective(self.comm, "lam", _check_lam, owned, allow_negative)
        lam_local = self.halo.update(owned)
        return collective(self.comm, "the dissipation",
                          _nothing if self.local is None else self.local.dissipation,
                          lam_local, allow_negative=True)  # checked on the owned values

    def column_map(self, rules, *, rows_from=None):
        """Boundary conditions: ``rules`` applied to every rank's columns (collective).

        Parameters
        ----------
        rules : callable
            ``rules(bc)`` adds rules to a
            :class:`~sparse_meshfree.solvers.boundary.BoundaryConditions` and returns
            it, e.g. ``lambda bc: bc.symmetry_axis().dirichlet(0.0)``; values are
            numbers or callables of points. The targets are the unknowns: a flux or
            Robin rule holds at targets (their operator rows are replaced by the
            boundary rows, built with ``boundary_delta`` by the rank that owns them);
            its normals come from ``normals=`` here or from the rule.
        rows_from : DistributedColumnMap, optional
            An earlier map of the same rules: its columns and boundary rows are reused
            and only the values are new (boundary values that depend on time).

        Returns
        -------
        DistributedColumnMap
            ``reduce(name, rhs, lam=None, scale=1.0)`` gives the PETSc system.
        """
        from .boundary import DistributedColumnMap
        return DistributedColumnMap(self, rules, rows_from=rows_from)

    # -- back to the serial numbering ---------------------------------------------
    def _serial_columns(self, layout: Layout, numbers: np.ndarray) -> np.ndarray:
        """Serial column of each global column number (of the local set's entities)."""
        e = layout.col_components
        entity, comp = np.divmod(numbers, e)
        rec = self._local_records
        if layout.columns == "particles":
            known, serial, total = rec["p"], rec["id"], self.n_particles
        else:
            have = rec["t"] >= 0
            known, serial, total = rec["t"][have], rec["row"][have], self.n_targets
        order = np.argsort(known)
        pos = np.searchsorted(known[order], entity)
        pos = np.minimum(pos, max(len(known) - 1, 0))
        if len(entity) and not (known[order][pos] == entity).all():
            raise ValueError("the matrix has a column outside this rank's local set; gather() "
                             "takes matrices of this object's layouts")
        return comp * total + serial[order][pos]

    def gather(self, mat, *, root: int = 0, like: str | None = None):
        """The whole matrix on ``root`` in the serial numbering (collective).

        For tests and small problems: ``root`` holds every entry.

        Parameters
        ----------
        mat : petsc4py.PETSc.Mat
            One of this object's matrices, or (with ``like``) one of the same layout.
        root : int, optional
        like : str, optional
            Operator name whose layout ``mat`` has (for matrices PETSc made, such as
            ``mat.copy()``, which carry no layout).

        Returns
        -------
        csr_array or None
            On ``root``: ``(c*M, e*N)`` canonical CSR, component-major as the serial
            :class:`Operators` returns; ``None`` on the other ranks.
        """
        layout = self._layout(like) if like is not None else \
            mat.getAttr("sparse_meshfree.layout")
        if not isinstance(layout, Layout):
            raise ValueError("gather() takes a matrix made by this DistributedOperators, or "
                             "like= the operator whose layout it has")
        c, e = layout.row_components, layout.col_components
        r0, r1 = mat.getOwnershipRange()
        ai, aj, av = mat.getValuesCSR()
        counts = np.diff(ai)
        g = np.repeat(np.arange(r0, r1, dtype=np.int64), counts)
        target, comp = np.divmod(g, c)
        rows = comp * self.n_targets + self.serial_rows[target - self.target_start]
        cols = self._serial_columns(layout, np.asarray(aj, dtype=np.int64))
        rec = np.zeros(len(av), dtype=[("r", np.int64), ("c", np.int64), ("v", np.float64)])
        rec["r"], rec["c"], rec["v"] = rows, cols, av
        allrec = gather_records(self.comm, rec, root=root)
        if allrec is None:
            return None
        n_cols = self.n_particles if layout.columns == "particles" else self.n_targets
        out = sparse.csr_array((allrec["v"], (allrec["r"], allrec["c"])),
                               shape=(c * self.n_targets, e * n_cols))
        out.sum_duplicates()
        out.sort_indices()
        return out

    def gather_vector(self, vec, *, root: int = 0, kind: str | None = None):
        """A Vec of this object's layouts on ``root`` in the serial order (collective).

        Parameters
        ----------
        vec : petsc4py.PETSc.Vec
            Made by :meth:`vector` (which records its layout), or any Vec of the
            particle or target layout with ``kind`` given (e.g. ``createVecs()``
            of a matrix: right vectors are particles, left ones targets).
        root : int, optional
        kind : {"particles", "targets"}, optional

        Returns
        -------
        (N,), (N, k), (M,) or (M, k) float array on ``root``, None elsewhere
        """
        k = max(vec.getBlockSize(), 1)
        if kind is None:
            kind = (vec.getAttr("sparse_meshfree.layout") or (None,))[0]
        if kind not in ("particles", "targets"):
            raise ValueError("gather_vector needs kind='particles' or 'targets' for a Vec that "
                             "this object did not make")
        serial = self.serial_index if kind == "particles" else self.serial_rows
        total = self.n_particles if kind == "particles" else self.n_targets
        n_local = len(serial)
        if vec.getLocalSize() != k * n_local:
            raise ValueError(f"vec has {vec.getLocalSize()} local entries, expected {k} x "
                             f"{n_local} for the {kind} layout")
        rec = np.zeros(n_local, dtype=[("i", np.int64), ("v", np.float64, (k,))])
        rec["i"], rec["v"] = serial, np.asarray(vec.getArray(readonly=True)).reshape(n_local, k)
        allrec = gather_records(self.comm, rec, root=root)
        if allrec is None:
            return None
        out = np.empty((total, k))
        out[allrec["i"]] = allrec["v"]
        return out[:, 0] if k == 1 else out

    def matrix_info(self, mat) -> dict:
        """``mat.getInfo()`` summed over the ranks (``"mallocs"``: 0 when preallocated exactly).

        Returns
        -------
        dict of str to float
        """
        return mat.getInfo(petsc().Mat.InfoType.GLOBAL_SUM)

    def __repr__(self) -> str:
        return (f"DistributedOperators(N={self.n_particles}, M={self.n_targets}, d={self.dim}, "
                f"coords={self.coords_name!r}, ranks={self.comm.size}, rank={self.comm.rank}: "
                f"{self.n_owned} owned, {self.n_halo} halo, {self.n_owned_targets} targets)")
