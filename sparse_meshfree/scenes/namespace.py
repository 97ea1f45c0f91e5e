"""The names a scene's expressions see: coordinates (and their aliases) and parameters."""

from __future__ import annotations

import numpy as np

from .expressions import Expression

__all__ = ["Namespace"]


class Namespace:
    """Coordinates and parameters for expressions, at a set of points.

    Parameters
    ----------
    scene : Scene
    points : (N, d) float array
        Where the expressions are evaluated.

    Attributes
    ----------
    values : dict of str to float or (N,) float array
        The scene's parameters and the coordinates under both their names
        (``x, y, z`` or ``r, z`` and the generic ``xi1, xi2, xi3``).
    names : tuple of str
    n : int
    """

    def __init__(self, scene, points: np.ndarray):
        self.values = dict(scene.parameters)
        names = scene.coordinate_names
        d = scene.dim
        for a in range(d):
            self.values[names[a]] = points[:, a]
            self.values[names[d + a]] = points[:, a]
        self.names = tuple(self.values)
        self.n = points.shape[0]

    def evaluate(self, text, where) -> np.ndarray:
        """Evaluate expression ``text`` (for the scene key ``where``) at every point.

        Returns
        -------
        (N,) float array
        """
        return Expression(text, self.names, where=where).evaluate(self.values, shape=(self.n,))
