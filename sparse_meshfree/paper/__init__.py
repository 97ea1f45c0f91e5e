"""Paper layer: the reproduction of Ma & Zhao's Tables 2, 4 and 6 from the matrices.

* :mod:`~sparse_meshfree.paper.tables`: the printed tables;
* :mod:`~sparse_meshfree.paper.problems`: the paper's test functions (Eqs. 39-53)
  and their exact operators;
* :mod:`~sparse_meshfree.paper.verification`: one study (errors per level);
* :mod:`~sparse_meshfree.paper.comparison`: our rows beside the printed ones;
* :mod:`~sparse_meshfree.paper.reproduction`: every study of the three tables;
* :mod:`~sparse_meshfree.paper.investigation`, :mod:`~sparse_meshfree.paper.evidence`:
  the numbers behind the places where ours and the print differ;
* :mod:`~sparse_meshfree.paper.report`, :mod:`~sparse_meshfree.paper.figures`:
  ``docs/verification.md`` and its figures;
* :mod:`~sparse_meshfree.paper.correction_study`, :mod:`~sparse_meshfree.paper.analytic`:
  the corrections beyond the paper, measured on analytic fields (``compare``).

This layer imports the core and the solvers; the core never imports it. The
names of the 0.1.0 module ``sparse_meshfree.paper`` (the printed tables) are
re-exported here.
"""

from .tables import TABLES, PaperTable, PrintedRow, get_table

__all__ = ["TABLES", "PaperTable", "PrintedRow", "get_table"]
