"""Figures through matplotlib's object API, never its global state.

The library, its commands and its examples draw on a :class:`~matplotlib.figure.Figure`
attached to an Agg canvas and save it; they never call ``pyplot`` or
``matplotlib.use``, so a user's interactive backend and open figures are left alone.

Examples
--------
>>> import tempfile, pathlib
>>> fig = figure(4, 3)
>>> ax = fig.add_subplot()
>>> _ = ax.plot([0, 1], [1, 0])
>>> path = save(fig, pathlib.Path(tempfile.mkdtemp()) / "line.png")
>>> path.stat().st_size > 0
True
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .files import atomic_write

if TYPE_CHECKING:  # matplotlib is imported by the first figure (0.6 s off every import)
    from matplotlib.figure import Figure

__all__ = ["figure", "save"]


def figure(width: float, height: float, **options) -> Figure:
    """A new figure on its own Agg canvas (constrained layout unless ``layout=`` is given).

    Parameters
    ----------
    width, height : float
        Inches.
    **options
        Further keywords of :class:`~matplotlib.figure.Figure`.

    Returns
    -------
    Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), **{"layout": "constrained", **options})
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path, *, dpi: int = 110, file=None) -> Path:
    """Write ``fig`` to ``path`` (PNG unless the suffix names another format).

    Through :func:`~sparse_meshfree.files.atomic_write`: a temporary file renamed into
    place, so an interrupted save leaves the previous figure.

    Parameters
    ----------
    fig : Figure
    path : str or Path
    dpi : int, optional
    file : binary file object, optional
        Write there instead (e.g. a file of :class:`~sparse_meshfree.files.StagedFiles`);
        ``path`` is then only returned.

    Returns
    -------
    Path
    """
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    if file is not None:
        fig.savefig(file, dpi=dpi, format=fmt)
        return path
    with atomic_write(path) as fh:
        fig.savefig(fh, dpi=dpi, format=fmt)
    return path
