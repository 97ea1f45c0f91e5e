"""Results out through meshio: VTU files and XDMF time series, read back with meshio."""

from __future__ import annotations

import meshio
import numpy as np
import pytest
from _hand_annulus import annulus

from sparse_meshfree import write_vtu, write_xdmf_series


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_vtu_round_trip(tmp_path, dim):
    rng = np.random.default_rng(dim)
    pts = rng.uniform(size=(17, dim))
    grad = rng.normal(size=(17, dim))
    path = write_vtu(tmp_path / "p.vtu", pts, {"u": pts.sum(axis=1), "grad u": grad})
    mesh = meshio.read(path)
    np.testing.assert_allclose(mesh.points[:, :dim], pts)
    assert not mesh.points[:, dim:].any()
    np.testing.assert_allclose(mesh.point_data["u"], pts.sum(axis=1))
    got = mesh.point_data["grad_u"]
    np.testing.assert_allclose(got[:, :dim], grad)
    assert mesh.cells[0].type == "vertex" and len(mesh.cells[0].data) == 17


def test_vtu_normals_of_a_boundary(tmp_path):
    cloud = annulus(1 / 8)
    p = cloud.particles
    path = write_vtu(tmp_path / "a.vtu", p.points, {"boundary": cloud.boundary.astype(float)},
                     normals=cloud.normals)
    mesh = meshio.read(path)
    np.testing.assert_allclose(mesh.point_data["normals"][:, :2], cloud.normals)


def test_xdmf_series_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    pts = rng.uniform(size=(11, 2))
    times = np.array([0.0, 0.5, 1.25])
    series = rng.normal(size=(3, 11))
    path = write_xdmf_series(tmp_path / "s.xdmf", pts, times, {"solution": series},
                             static={"exact": series[-1]})
    with meshio.xdmf.TimeSeriesReader(path) as reader:
        points, _ = reader.read_points_cells()
        np.testing.assert_allclose(points[:, :2], pts)
        assert reader.num_steps == 3
        for k in range(3):
            t, data, _ = reader.read_data(k)
            assert t == times[k]
            np.testing.assert_allclose(data["solution"], series[k])
            np.testing.assert_allclose(data["exact"], series[-1])


@pytest.mark.parametrize("bad, match", [
    ({"u": np.zeros(3)}, "one row per particle"),
    ({"": np.zeros(4)}, "non-empty strings"),
])
def test_bad_data(tmp_path, bad, match):
    with pytest.raises(ValueError, match=match):
        write_vtu(tmp_path / "x.vtu", np.zeros((4, 2)), bad)
    assert not (tmp_path / "x.vtu").exists()


def test_bad_series_shape(tmp_path):
    with pytest.raises(ValueError, match="one row per time"):
        write_xdmf_series(tmp_path / "x.xdmf", np.zeros((4, 2)), [0.0, 1.0],
                          {"u": np.zeros((3, 4))})
