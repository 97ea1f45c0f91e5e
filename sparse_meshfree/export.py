"""Particles and their fields out through meshio: VTU files and XDMF time series.

ParaView and PyVista open both. The particles are written as ``vertex`` cells
(one per particle), the points padded to 3D with zeros; every field is point
data: ``(M,)`` arrays as scalars, ``(M, 2)`` or ``(M, 3)`` arrays (a gradient,
the boundary normals) as 3-component vectors, other widths as they are.

* :func:`write_vtu`: one VTU (XML, binary) file;
* :func:`write_xdmf_series`: one XDMF file holding every time of a series
  (``meshio.xdmf.TimeSeriesWriter``, the arrays inline as XML so that no HDF5
  library is needed).

Both write to a temporary file next to the destination and rename it into place
(or copy it into an open binary file, ``file=``, for
:class:`~sparse_meshfree.files.StagedFiles`).

Examples
--------
>>> import tempfile, pathlib, numpy as np, meshio
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
>>> path = write_vtu(d / "p.vtu", pts, {"u": np.array([1.0, 2.0, 3.0])},
...                  normals=np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 1.0]]))
>>> mesh = meshio.read(path)
>>> mesh.point_data["u"].tolist(), mesh.point_data["normals"].shape
([1.0, 2.0, 3.0], (3, 3))
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from .files import atomic_write
from .validation import as_float_array

__all__ = ["particle_mesh", "write_vtu", "write_xdmf_series"]


def _meshio():
    """meshio, imported when first used (it takes most of a second to import)."""
    import meshio

    return meshio


def _point_array(name: str, value, m: int) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.ndim not in (1, 2) or v.shape[0] != m:
        raise ValueError(f"data[{name!r}] must have one row per particle ({m}), got shape "
                         f"{v.shape}")
    if v.ndim == 2 and v.shape[1] == 2:  # a 2D vector: a VTK vector has 3 components
        v = np.concatenate([v, np.zeros((m, 1))], axis=1)
    return np.ascontiguousarray(v)


def _point_data(data: dict, m: int, normals) -> dict:
    out = {}
    for name, value in (data or {}).items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"data keys must be non-empty strings, got {name!r}")
        out[name.replace(" ", "_")] = _point_array(name, value, m)
    if normals is not None:
        out["normals"] = _point_array("normals", normals, m)
    return out


def particle_mesh(points, data=None, *, normals=None):
    """The particles as a meshio mesh of ``vertex`` cells with point data.

    Parameters
    ----------
    points : (M, d) float array
        ``d`` = 1, 2 or 3 (padded to 3D with zeros).
    data : dict of str to (M,) or (M, c) float array, optional
        Point data.
    normals : (M, d) float array, optional
        Written as the vector field ``normals`` (zero away from the boundary).

    Returns
    -------
    meshio.Mesh
    """
    pts = as_float_array("points", points, ndim=2)
    m, d = pts.shape
    if not 1 <= d <= 3:
        raise ValueError(f"points must have 1, 2 or 3 coordinates, got shape {pts.shape}")
    xyz = np.zeros((m, 3))
    xyz[:, :d] = pts
    cells = [("vertex", np.arange(m, dtype=np.int64).reshape(-1, 1))]
    return _meshio().Mesh(xyz, cells, point_data=_point_data(data, m, normals))


def _write_through_temporary(path: Path, file, write) -> Path:
    """Run ``write(temporary_path)``, then copy into ``file`` or rename onto ``path``."""
    with tempfile.TemporaryDirectory() as tmp:
        staged = Path(tmp) / path.name
        write(staged)
        if file is not None:
            with open(staged, "rb") as src:
                shutil.copyfileobj(src, file)
        else:
            with atomic_write(path) as fh, open(staged, "rb") as src:
                shutil.copyfileobj(src, fh)
    return path


def write_vtu(path, points, data=None, *, normals=None, file=None) -> Path:
    """Write particles and their fields as one VTU file.

    Parameters
    ----------
    path : str or Path
        Destination ``.vtu``.
    points : (M, d) float array
    data : dict of str to (M,) or (M, c) float array, optional
    normals : (M, d) float array, optional
    file : binary file object, optional
        Write the bytes there instead (``path`` is then only returned).

    Returns
    -------
    Path
    """
    path = Path(path)
    mesh = particle_mesh(points, data, normals=normals)
    return _write_through_temporary(
        path, file, lambda p: _meshio().write(p, mesh, file_format="vtu", binary=True))


def write_xdmf_series(path, points, times, series, *, static=None, normals=None,
                      file=None) -> Path:
    """Write a time series of fields on fixed particles as one XDMF file.

    Parameters
    ----------
    path : str or Path
        Destination ``.xdmf``.
    points : (M, d) float array
    times : (K,) float array
    series : dict of str to (K, M) or (K, M, c) float array
        The fields at each time (e.g. ``{"solution": U}``).
    static : dict of str to (M,) float array, optional
        Fields written with every time (e.g. an exact solution at the end).
    normals : (M, d) float array, optional
        Written with every time as the vector field ``normals``.
    file : binary file object, optional
        Write the bytes there instead.

    Returns
    -------
    Path
    """
    path = Path(path)
    t = as_float_array("times", times, ndim=1)
    mesh = particle_mesh(points, static, normals=normals)
    m = len(mesh.points)
    fields = {}
    for name, values in series.items():
        v = np.asarray(values, dtype=float)
        if v.shape[:2] != (len(t), m):
            raise ValueError(f"series[{name!r}] must have shape ({len(t)}, {m}, ...), one row "
                             f"per time and particle, got {v.shape}")
        fields[name] = v

    def write(target):
        with _meshio().xdmf.TimeSeriesWriter(target, data_format="XML") as writer:
            writer.write_points_cells(mesh.points, mesh.cells)
            for k, tk in enumerate(t):
                data = dict(mesh.point_data)
                data.update({name: _point_array(name, v[k], m) for name, v in fields.items()})
                writer.write_data(float(tk), point_data=data)

    return _write_through_temporary(path, file, write)
