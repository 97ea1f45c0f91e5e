"""Moving particle data between ranks: one all-to-all, and the halo plan.

:func:`alltoall` sends records (rows of a numpy structured array) to the
ranks named per record, in one ``Alltoallv`` of bytes. :class:`Halo` is the
plan of a halo: which of its owned particles each rank sends to which
neighbour, and where the received ones go; :meth:`Halo.update` refreshes
halo copies of owned values with one neighbourhood ``Alltoallv`` over a
distributed-graph communicator (only neighbours exchange anything).
"""

from __future__ import annotations

import numpy as np

from ..solvers.petsc import mpi_module as mpi

__all__ = ["Halo", "alltoall", "collective", "gather_records"]


def _displacements(counts: np.ndarray) -> np.ndarray:
    out = np.zeros(len(counts), dtype=np.int64)
    np.cumsum(counts[:-1], out=out[1:])
    return out


def alltoall(comm, records: np.ndarray, dest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Send each record to the rank ``dest`` names; collective over ``comm``.

    Parameters
    ----------
    comm : mpi4py.MPI.Intracomm
    records : (n,) structured array
        The same dtype on every rank.
    dest : (n,) int array
        Destination rank of each record.

    Returns
    -------
    received : (r,) structured array
        The records sent to this rank, by source rank, each source's in its order.
    sources : (r,) int64 array
        The rank each received record came from.
    """
    MPI = mpi()
    size = comm.size
    dest = np.asarray(dest, dtype=np.int64)
    order = np.argsort(dest, kind="stable")
    send = np.ascontiguousarray(records[order])
    counts = np.bincount(dest, minlength=size).astype(np.int64)
    recv_counts = np.zeros(size, dtype=np.int64)
    comm.Alltoall(counts, recv_counts)
    received = np.empty(int(recv_counts.sum()), dtype=records.dtype)
    item = records.dtype.itemsize
    comm.Alltoallv([send.view(np.uint8), (counts * item, _displacements(counts) * item),
                    MPI.BYTE],
                   [received.view(np.uint8),
                    (recv_counts * item, _displacements(recv_counts) * item), MPI.BYTE])
    return received, np.repeat(np.arange(size, dtype=np.int64), recv_counts)


class Halo:
    """The halo plan: owned values sent to neighbours, received values placed in the halo.

    Parameters
    ----------
    comm : mpi4py.MPI.Intracomm
    send_ranks, send_counts : (s,) int arrays
        The neighbours this rank sends to, and how many values each.
    send_index : (sum(send_counts),) int array
        Positions (in the owned arrays) of the values sent, grouped by neighbour.
    recv_ranks, recv_counts : (q,) int arrays
        The neighbours this rank receives from, and how many values from each.
    recv_index : (sum(recv_counts),) int array
        Positions (in the local arrays: owned and halo) where received values go,
        grouped by neighbour in the order they were sent.
    owned_index : (n_owned,) int array
        Positions of the owned values in the local arrays.
    n_local : int
        Length of the local arrays.
    """

    def __init__(self, comm, send_ranks, send_counts, send_index, recv_ranks, recv_counts,
                 recv_index, owned_index, n_local):
        MPI = mpi()
        self.send_counts = np.asarray(send_counts, dtype=np.int64)
        self.recv_counts = np.asarray(recv_counts, dtype=np.int64)
        self.send_index = np.asarray(send_index, dtype=np.int64)
        self.recv_index = np.asarray(recv_index, dtype=np.int64)
        self.owned_index = np.asarray(owned_index, dtype=np.int64)
        self.n_local = int(n_local)
        self.neighbours = comm.Create_dist_graph_adjacent(
            [int(r) for r in recv_ranks], [int(r) for r in send_ranks], reorder=False)
        self._mpi = MPI

    @property
    def n_halo(self) -> int:
        """Number of halo values received per update."""
        return int(self.recv_counts.sum())

    def update(self, owned: np.ndarray) -> np.ndarray:
        """Local values (owned and halo) from owned values: one neighbourhood exchange.

        Collective over the communicator.

        Parameters
        ----------
        owned : (n_owned,) or (n_owned, k) float array

        Returns
        -------
        (n_local,) or (n_local, k) float64 array
        """
        owned = np.ascontiguousarray(owned, dtype=np.float64)
        if owned.shape[:1] != self.owned_index.shape:
            raise ValueError(f"owned values must have {len(self.owned_index)} rows, one per "
                             f"owned particle, got shape {owned.shape}")
        width = int(np.prod(owned.shape[1:], dtype=np.int64))
        out = np.empty((self.n_local, *owned.shape[1:]))
        out[self.owned_index] = owned
        send = np.ascontiguousarray(owned[self.send_index])
        recv = np.empty((self.n_halo, *owned.shape[1:]))
        MPI = self._mpi
        self.neighbours.Neighbor_alltoallv(
            [send, (self.send_counts * width, _displacements(self.send_counts) * width),
             MPI.DOUBLE],
            [recv, (self.recv_counts * width, _displacements(self.recv_counts) * width),
             MPI.DOUBLE])
        out[self.recv_index] = recv
        return out

    def free(self) -> None:
        """Release the neighbourhood communicator."""
        if self.neighbours is not None:
            self.neighbours.Free()
            self.neighbours = None


def gather_records(comm, records: np.ndarray, root: int = 0) -> np.ndarray | None:
    """Concatenate every rank's records on ``root`` (rank order); ``None`` elsewhere.

    Parameters
    ----------
    comm : mpi4py.MPI.Intracomm
    records : (n,) numpy array (structured or plain, the same dtype on every rank)
    root : int, optional

    Returns
    -------
    (sum of n,) numpy array on ``root``, None on the other ranks
    """
    MPI = mpi()
    records = np.ascontiguousarray(records)
    counts = np.array(comm.allgather(len(records)), dtype=np.int64)
    item = records.dtype.itemsize
    out = np.empty(int(counts.sum()), dtype=records.dtype) if comm.rank == root else None
    recv = [out.view(np.uint8), (counts * item, _displacements(counts) * item), MPI.BYTE] \
        if comm.rank == root else None
    comm.Gatherv(records.view(np.uint8), recv, root=root)
    return out


def collective(comm, what: str, fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` on every rank; if it raised on any rank, raise on all.

    A ``ValueError`` or ``TypeError`` on one rank (a bad argument, a boundary rule
    that claims nothing) would otherwise leave the other ranks waiting in their
    next collective call. The failing rank re-raises its own exception; the others
    raise ``ValueError`` naming the first failing rank and its message.

    Returns
    -------
    What ``fn`` returned on this rank.
    """
    try:
        result, error = fn(*args, **kwargs), None
    except (ValueError, TypeError) as exc:
        result, error = None, exc
    failed = comm.allgather(None if error is None else f"{type(error).__name__}: {error}")
    bad = [(rank, msg) for rank, msg in enumerate(failed) if msg is not None]
    if bad:
        if error is not None:
            raise error
        rank, msg = bad[0]
        raise ValueError(f"{what} failed on rank {rank}: {msg}")
    return result
