"""Sphinx configuration of the API reference (``python -m sphinx -W -b html docs
docs/_build/html``; ``pip install -e ".[docs]"`` installs what it needs).

The reference is generated from the numpydoc docstrings (``sphinx.ext.napoleon``);
the other pages of ``docs/`` are markdown, read on their own and not built here.
"""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

import sparse_meshfree

project = "sparse_meshfree"
author = "the sparse_meshfree developers"
copyright = "the sparse_meshfree developers"
release = sparse_meshfree.__version__
version = ".".join(release.split(".")[:2])

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax"]

# only the reST pages are sources; the markdown pages, generated reports and figures are not
source_suffix = {".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "full", "figures", "img", "scale-out", "**/*.md"]

napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_preprocess_types = False
# "Attributes" sections as fields of their class, not as attribute entries of their own (a
# dataclass's fields would otherwise be described twice: by the section and as members)
napoleon_use_ivar = True

autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the docstrings give the types and shapes
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
# the distributed layer's optional dependencies (MPI, PETSc) need not be installed
autodoc_mock_imports = ["mpi4py", "petsc4py"]

html_theme = "alabaster"
html_static_path: list[str] = []
html_title = f"sparse_meshfree {release}"


def _defining_comment(name: str, obj) -> list[str] | None:
    """The ``#:`` comment above the assignment of a re-exported constant ``name``, from the
    module of the package that defines it (autodoc looks only in the re-exporting one)."""
    from sphinx.pycode import ModuleAnalyzer

    attr = name.rsplit(".", 1)[-1]
    for modname, module in sorted(sys.modules.items()):
        if not modname.startswith("sparse_meshfree") or getattr(module, attr, None) is not obj:
            continue
        try:
            docs = ModuleAnalyzer.for_module(modname).find_attr_docs()
        except Exception:  # a module without source (or not analysable)
            continue
        if ("", attr) in docs:
            return [line for line in docs["", attr] if line.strip()] + [""]
    return None


def _constant_docs(app, what, name, obj, options, lines):
    """A re-exported constant gets its own comment, not the docstring of its type."""
    own = (type(obj).__doc__ or "").strip()
    if what == "data" and (not lines or not lines[0].strip() or own.startswith(lines[0].strip())):
        lines[:] = _defining_comment(name, obj) or [""]


def setup(app):
    """Register the constants' docstring hook."""
    app.connect("autodoc-process-docstring", _constant_docs)
