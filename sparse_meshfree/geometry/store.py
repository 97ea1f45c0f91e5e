"""The particles placed so far, in the background grid of :mod:`._front`."""

from __future__ import annotations

import numpy as np

from . import _front

__all__ = ["Store"]

#: Most cells of the background grid (the cell grows past the smallest spacing beyond it).
MAX_CELLS = 1 << 24


class Store:
    """Points (3 coordinates each), their spacing, and the grid that finds their neighbours.

    Parameters
    ----------
    lower, upper : (d,) float arrays
        A box holding every point that will be stored.
    cell : float
        Grid cell size (the smallest spacing expected: then a cell holds about one point).
    """

    def __init__(self, lower, upper, cell: float):
        d = len(lower)
        lo = np.zeros(3)
        hi = np.zeros(3)
        lo[:d], hi[:d] = lower, upper
        extent = hi - lo
        cells_per_axis = lambda c: np.where(np.arange(3) < d, np.ceil(extent / c) + 4, 1)  # noqa: E731
        while np.prod(cells_per_axis(cell)) > MAX_CELLS:
            cell *= 1.25
        self.shape = cells_per_axis(cell).astype(np.int64)
        self.lower = lo - np.where(np.arange(3) < d, 2.0 * cell, 0.0)
        self.inv_cell = 1.0 / cell
        self.head = np.full(int(np.prod(self.shape)), -1, dtype=np.int64)
        self.points = np.zeros((1024, 3))
        self.chain = np.full(1024, -1, dtype=np.int64)
        self.spacing = np.zeros(1024)
        self.n = 0

    def _reserve(self, extra: int):
        need = self.n + extra
        if need <= len(self.points):
            return
        cap = max(need, 2 * len(self.points))
        for name, fill in (("points", 0.0), ("chain", -1), ("spacing", 0.0)):
            old = getattr(self, name)
            new = np.full((cap, *old.shape[1:]), fill, dtype=old.dtype)
            new[:self.n] = old[:self.n]
            setattr(self, name, new)

    def _grid(self):
        return self.lower, self.inv_cell, self.shape

    def add(self, points: np.ndarray, spacing: np.ndarray) -> np.ndarray:
        """Store ``points`` (M, <=3) with no test; their store indices (M,)."""
        m = len(points)
        self._reserve(m)
        start = self.n
        self.points[start:start + m, :points.shape[1]] = points
        self.spacing[start:start + m] = spacing
        self.n += m
        _front.insert(self.points, self.chain, self.head, start, self.n, *self._grid())
        return np.arange(start, self.n)

    def accept(self, candidates: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Store the candidates (M, <=3) farther than ``radii`` (M,) from every stored point
        (earlier candidates included), in order; the mask (M,) of the accepted ones."""
        m = len(candidates)
        self._reserve(m)
        cand = np.zeros((m, 3))
        cand[:, :candidates.shape[1]] = candidates
        taken = np.zeros(m, dtype=bool)
        self.n = _front.accept(cand, np.ascontiguousarray(radii, dtype=float), self.points,
                               self.chain, self.head, self.n, *self._grid(), taken)
        return taken

    def free(self, probes: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """(M,) bool: no stored point within ``radii`` of each probe."""
        pr = np.zeros((len(probes), 3))
        pr[:, :probes.shape[1]] = probes
        out = np.zeros(len(probes), dtype=bool)
        _front.nearest_gap(pr, np.ascontiguousarray(radii, dtype=float), self.points,
                           self.chain, self.head, *self._grid(), out)
        return out

    def uncovered(self, out: np.ndarray, parent: np.ndarray) -> int:
        """2D: crossings of the particles' spacing circles no other disc covers
        (:func:`._front.uncovered_vertices`); how many were written to ``out``."""
        return _front.uncovered_vertices(self.points, self.spacing, self.n, self.chain,
                                         self.head, *self._grid(), out, parent)
