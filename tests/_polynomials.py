"""Random polynomials of a given degree with their exact derivatives (tests of ``correction=p``)."""

from __future__ import annotations

import numpy as np

from sparse_meshfree.polynomials import monomials


class Polynomial:
    """``f(x) = sum_alpha c_alpha ((x - x0) / s)^alpha`` over ``|alpha| <= degree``."""

    def __init__(self, dim, degree, seed, x0=0.3, s=0.7):
        self.exps = monomials(dim, degree)
        self.c = np.random.default_rng(seed).normal(size=len(self.exps))
        self.x0, self.s = x0, s

    def _eval(self, x, shift):
        """Evaluate the derivative of multi-index ``shift`` at ``x`` ``(N, d)``."""
        y = (np.asarray(x) - self.x0) / self.s
        out = np.zeros(len(y))
        for c, e in zip(self.c, self.exps, strict=True):
            e2 = e - shift
            if (e2 < 0).any():
                continue
            factor = c / self.s ** int(shift.sum())
            for a in range(len(e)):
                for j in range(shift[a]):
                    factor *= e[a] - j
            out += factor * np.prod(y ** e2, axis=1)
        return out

    def __call__(self, x):
        return self._eval(x, np.zeros(self.exps.shape[1], dtype=np.int64))

    def derivative(self, x, *axes):
        shift = np.zeros(self.exps.shape[1], dtype=np.int64)
        for a in axes:
            shift[a] += 1
        return self._eval(x, shift)

    def gradient(self, x):
        return np.stack([self.derivative(x, a) for a in range(self.exps.shape[1])], axis=1)

    def laplacian(self, x, k=0):
        """``sum_a f_aa + (k / x_1) f_1`` (the radial systems' metric term)."""
        out = sum(self.derivative(x, a, a) for a in range(self.exps.shape[1]))
        if k:
            out = out + k * self.derivative(x, 0) / np.asarray(x)[:, 0]
        return out
