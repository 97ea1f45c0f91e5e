"""The accuracy-against-cost study on irregular clouds (bench/irregular.py), on a tiny preset."""

from __future__ import annotations

import numpy as np
import pytest

from sparse_meshfree.bench import irregular
from sparse_meshfree.correction import CORRECTIONS

TINY = {"h": [1 / 8, 1 / 16], "jitter": [0.0, 0.3], "repeat": 1}


@pytest.fixture(scope="module")
def rows():
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(irregular.PRESETS, "tiny", TINY)
        return irregular.run("tiny")


def test_every_method_cloud_and_h_has_finite_errors(rows):
    done = [r for r in rows if r.get("cloud")]
    orders = [c for c in CORRECTIONS if c is not None]
    want = sum(len(irregular.deltas(c)) for c in orders) + len(irregular.RBF_FD)
    for cloud in ("lattice", "30% jitter"):
        for h in TINY["h"]:
            mine = [r for r in done if r["cloud"] == cloud and r["h"] == h
                    and r["method"] != "findiff"]
            assert len(mine) == want, (cloud, h, [r["label"] for r in mine])
    ok = [r for r in done if r.get("error") is not None]
    # every correction available today assembles on these clouds; a later order may fail
    # (recorded with its note), but 0, 1 and RBF-FD must not
    for r in done:
        if r["method"] == "rbf-fd" or r["label"].startswith(("correction 0", "correction 1")):
            assert r.get("error") is not None, r
    for r in ok:
        for key in ("lap_mean", "lap_max", "grad_mean", "per_row", "seconds", "bytes"):
            assert np.isfinite(r[key]) and r[key] >= 0, (r["label"], key, r[key])
    fine = [r for r in ok if r["h"] == TINY["h"][-1]]
    assert all(r["order_lap"] is not None and np.isfinite(r["order_lap"]) for r in fine)


def test_findiff_runs_on_the_lattice_only(rows):
    pytest.importorskip("findiff")
    fd = [r for r in rows if r["method"] == "findiff"]
    assert {r["cloud"] for r in fd} == {"lattice"} and len(fd) == 3 * len(TINY["h"])


def test_rbf_fd_beats_correction_1_on_the_jittered_cloud(rows):
    fine = {r["label"]: r for r in rows if r.get("cloud") == "30% jitter"
            and r["h"] == TINY["h"][-1]}
    assert (fine["RBF-FD r^3 + quartic, k = 45"]["lap_mean"]
            < fine["correction 1, delta 1.5"]["lap_mean"])
    assert fine["RBF-FD r^3 + cubic, k = 28"]["per_row"] == 28


def test_pareto_fronts_are_not_dominated(rows):
    fronts = irregular.fronts(rows)
    assert set(fronts) == {(c, k) for c in ("lattice", "30% jitter")
                           for k in ("per_row", "seconds")}
    for (cloud, cost), front in fronts.items():
        assert front
        pool = [r for r in rows if r.get("cloud") == cloud and r.get("error") is not None]
        if cost == "per_row":
            pool = [r for r in pool if r["h"] == TINY["h"][-1]]
        for f in front:
            assert not any(r[cost] <= f[cost] and r["error"] < f["error"]
                           and (r[cost] < f[cost] or r["error"] < f["error"]) for r in pool
                           if r is not f), (cloud, cost, f["label"])


def test_tables_and_plot(rows, tmp_path):
    text = irregular.markdown(rows)
    assert "RBF-FD r^3 + quartic, k = 45" in text and "Pareto front, 30% jitter" in text
    page = irregular.page(rows, command="python benchmarks/bench_irregular.py --docs",
                          figure="figures/irregular-pareto.png")
    assert "Against the figures quoted in the issue" in page and "8.8e-3" in page
    path = irregular.plot(rows, tmp_path / "pareto.png")
    assert path.stat().st_size > 10_000


def test_failures_are_recorded(monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("no stencil today")

    monkeypatch.setitem(irregular.PRESETS, "tiny", {**TINY, "h": [1 / 8], "jitter": [0.3]})
    monkeypatch.setattr(irregular.rbf_fd, "laplacian", broken)
    rows = irregular.run("tiny", corrections=[1])
    bad = [r for r in rows if r["method"] == "rbf-fd"]
    assert bad and all("RuntimeError: no stencil today" in r["note"] for r in bad)
    assert all(r.get("error") is None for r in bad)
    assert "no stencil today" in irregular.markdown(rows)
    with pytest.raises(ValueError, match=r"corrections must hold orders of \[0, 1"):
        irregular.run("tiny", corrections=[7])
    with pytest.raises(ValueError, match="preset must be one of"):
        irregular.run("huge")


def test_new_correction_orders_are_picked_up(monkeypatch):
    """An order added to CORRECTIONS (here a stand-in for 2) runs at deltas 1.5 to 2.25."""
    from sparse_meshfree import correction

    monkeypatch.setitem(correction.CORRECTIONS, 2, correction.FirstOrder)
    monkeypatch.setitem(irregular.PRESETS, "tiny", {**TINY, "h": [1 / 8], "jitter": [0.3]})
    rows = irregular.run("tiny")
    labels = [r["label"] for r in rows if r["label"].startswith("correction 2")]
    assert labels == [f"correction 2, delta {d:g}" for d in (1.5, 1.75, 2.0, 2.25)]
    assert all(r.get("error") is not None for r in rows if r["label"] in labels)


def test_logged_warnings_are_recorded():
    import logging

    def build():
        logging.getLogger("sparse_meshfree.assembly").warning("3 rows fall back to Shepard")
        return 1

    seconds, out, notes = irregular._timed(build, 2)
    assert out == 1 and seconds >= 0 and notes == ["3 rows fall back to Shepard"]
