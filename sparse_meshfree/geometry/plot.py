"""A picture of a fill: the particles coloured by their spacing, the boundary normals."""

from __future__ import annotations

import numpy as np

from ..plotting import figure, save

__all__ = ["plot_fill"]


def plot_fill(particles, path, *, title: str = "", zoom=None, dpi: int = 130):
    """Draw a 2D fill and save it.

    Parameters
    ----------
    particles : Particles
        2D, from :func:`~sparse_meshfree.fill`.
    path : str or Path
        The image file (its directory is made).
    title : str, optional
    zoom : ((2,) float array, float), optional
        ``(centre, half-width)`` of a second panel, close up (default: about the first
        boundary particle, 12 of its spacings wide).
    dpi : int, optional

    Returns
    -------
    Path
        The file written.
    """
    x, h = particles.points, np.broadcast_to(particles.h, (particles.n,))
    b = particles.boundary
    if zoom is None:
        k = int(np.flatnonzero(b)[0]) if b.any() else 0
        zoom = (x[k], 5.0 * h[k])
    fig = figure(11, 5.2)
    axes = fig.subplots(1, 2)
    for ax, close in zip(axes, (False, True), strict=True):
        size = 40.0 if close else max(0.3, 2e4 / particles.n)
        sc = ax.scatter(x[:, 0], x[:, 1], c=h, s=size, cmap="viridis", linewidths=0)
        ax.scatter(x[b, 0], x[b, 1], s=size * 1.6, facecolors="none", edgecolors="C3",
                   linewidths=0.6)
        if close:
            c, w = zoom
            ax.quiver(x[b, 0], x[b, 1], particles.normals[b, 0], particles.normals[b, 1],
                      color="C3", angles="xy", scale_units="xy", scale=1.0 / (1.5 * h[b].mean()),
                      width=0.006, zorder=3)
            ax.set_xlim(c[0] - w, c[0] + w)
            ax.set_ylim(c[1] - w, c[1] + w)
            ax.set_aspect("equal", adjustable="box")
            ax.set_title("close up: boundary particles (red) and their outward normals")
        else:
            ax.set_title(f"{particles.n} particles, {int(b.sum())} on the boundary")
        ax.set_aspect("equal")
    fig.colorbar(sc, ax=axes, label="spacing h", shrink=0.8)
    if title:
        fig.suptitle(title)
    return save(fig, path, dpi=dpi)
