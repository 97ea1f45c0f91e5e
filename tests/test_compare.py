"""The ``compare`` command (quick sizes)."""

from __future__ import annotations

import pytest

from sparse_meshfree.cli import main


def test_compare_prints_tables(capsys):
    assert main(["compare", "--quick", "--cases", "axis-sph1d", "--schemes", "paper,1"]) == 0
    out = capsys.readouterr()
    assert "== axis-sph1d" in out.out
    assert "axis-sph1d: h = 0.0125" in out.err  # progress goes to stderr
    rows = {tuple(r.split()[:2]): r.split() for r in out.out.splitlines() if len(r.split()) > 2}
    assert float(rows[("divergence", "1")][-2]) > 1.9  # corrected: converges at the axis
    assert float(rows[("laplacian", "1")][-2]) > 1.9
    assert float(rows[("laplacian", "0")][-2]) < 0.5  # "paper" is scheme 0


def test_compare_runs_every_correction(capsys):
    """``--schemes all``: corrections 0-4 (and the raw kernel, F&M's Laplacian), each with
    its rows; the help names every scheme."""
    from sparse_meshfree.cli.compare import SCHEMES

    assert list(SCHEMES) == ["raw", "0", "1", "1-fm", "2", "3", "4"]
    assert all(" " not in name for name in SCHEMES)
    assert main(["compare", "--help"]) == 0
    helptext = " ".join(capsys.readouterr().out.split())
    for name in SCHEMES:
        assert f"{name}: " in helptext, name
    assert main(["compare", "--quick", "--cases", "lattice", "--schemes", "all"]) == 0
    rows = {tuple(r.split()[:2]) for r in capsys.readouterr().out.splitlines()
            if len(r.split()) > 2}
    for name in SCHEMES:
        assert ("laplacian", name) in rows and ("seconds", name) in rows, name


def test_compare_markdown_between_markers(tmp_path, capsys):
    doc = tmp_path / "doc.md"
    doc.write_text("intro\n<!-- compare:begin -->\nold\n<!-- compare:end -->\ntail\n")
    assert main(["compare", "--quick", "--cases", "axis-cyl1d", "--schemes", "1",
                 "--markdown", "--output", str(doc), "--plot", str(tmp_path / "f.png")]) == 0
    text = doc.read_text()
    assert text.startswith("intro\n<!-- compare:begin -->") and text.endswith("tail\n")
    assert "old" not in text and "| laplacian | 1 |" in text
    assert "`sparse-meshfree compare --quick --cases axis-cyl1d --schemes 1`" in text
    assert (tmp_path / "f.png").stat().st_size > 0


@pytest.mark.parametrize("args, match", [
    (["--cases", "nowhere"], "--cases: unknown ['nowhere']"),
    (["--schemes", "5"], "--schemes: unknown ['5']"),
    (["--schemes", "0 (paper)"], "--schemes: unknown ['0 (paper)']"),
])
def test_compare_bad_arguments(args, match, capsys):
    assert main(["compare", "--quick", *args]) == 2
    assert match in capsys.readouterr().err
