"""The API reference (docs/api.rst, built by Sphinx in .ci/run) lists every public name."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"

#: The packages whose ``__all__`` the reference covers.
PACKAGES = ["sparse_meshfree", "sparse_meshfree.geometry", "sparse_meshfree.solvers",
            "sparse_meshfree.paper",
            "sparse_meshfree.scenes", "sparse_meshfree.distributed", "sparse_meshfree.bench",
            "sparse_meshfree.cli"]


def _documented(text: str) -> dict[str, set[str]]:
    """Names documented (``.. autoX:: name``) or cross-referenced, per current module."""
    out: dict[str, set[str]] = {}
    module = "sparse_meshfree"
    for line in text.splitlines():
        found = re.match(r"\.\. currentmodule:: (\S+)", line)
        if found:
            module = found.group(1)
            continue
        found = re.match(r"\.\. auto(?:class|function|data|exception):: (\S+)", line)
        if found:
            out.setdefault(module, set()).add(found.group(1))
        for ref in re.findall(r":obj:`~?([\w.]+)`", line):
            name = ref.rpartition(".")[2]
            out.setdefault(module, set()).add(name)
    return out


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_name_is_in_the_api_reference(package):
    names = importlib.import_module(package).__all__
    documented = _documented((DOCS / "api.rst").read_text())
    missing = [n for n in names if n not in documented.get(package, set())]
    assert not missing, f"{package}: not in docs/api.rst: {missing}"


def test_the_reference_is_built_by_ci():
    ci = (DOCS.parent / ".ci" / "run").read_text()
    assert "python3 -m sphinx -W -q -b html docs docs/_build/html" in ci
    assert '".[docs]"' in ci
    assert "/docs/_build/" in (DOCS.parent / ".gitignore").read_text().splitlines()
