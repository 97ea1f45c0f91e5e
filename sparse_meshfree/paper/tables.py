"""The paper's computation parameters (Tables 1, 3, 5) and printed results (Tables 2, 4, 6).

Values are transcribed from Ma & Zhao (2018). Relative errors are stored as
fractions (the paper prints per cent) and are the paper's ``||e~_{h=0.01}||``
column; ``order`` is its ``p-hat`` column, Eq. 38 between the two finest levels.

The set-up (:class:`PaperSetup`) records what the paper leaves implicit, as
established by trial against its tables (``docs/verification.md`` has the
evidence): cell-centred lattices with volumes ``h^d``, ghost layers carrying
boundary values, errors over the in-domain particles, the zero-order RKPM
(Shepard) correction, and, in 1D and in radial systems, ghosts beyond
``xi_1 = 0`` carrying the mirror values of the axis symmetry condition.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["TABLES", "PaperTable", "PrintedRow", "get_table"]


@dataclass(frozen=True)
class PrintedRow:
    """One printed row: errors at each level, relative error at h = 0.01, p-hat.

    Attributes
    ----------
    errors : tuple of float
        ``||e_h||`` (Eq. 36) at the table's levels.
    relative : float
        ``||e_{h=0.01}|| / Lambda`` as a fraction.
    order : float
        ``p-hat`` (Eq. 38) between the two finest levels.
    """

    errors: tuple
    relative: float
    order: float


@dataclass(frozen=True)
class PaperTable:
    """A results table of the paper with the parameters of its runs.

    Attributes
    ----------
    number : int
        Results table (2, 4 or 6).
    parameters : int
        Table of computation parameters (1, 3 or 5).
    dim : int
    h_printed : tuple of str
        Level labels as printed.
    h : tuple of float
        Spacings used (``0.0067`` is ``1/150``: whole cells on ``[0, 1]``).
    coords : tuple of str
        Coordinate systems of the rows.
    deltas : tuple of float
        Support scale factors of the rows.
    rows : dict
        ``(operator, coords, delta) -> PrintedRow``.
    mirror_axis : dict
        ``coords -> bool``: ghosts beyond ``xi_1 = 0`` carry mirror values.
    relative_h : float
        Level of the relative-error column.
    figures : str
        The paper's figures of this model.
    """

    number: int
    parameters: int
    dim: int
    h_printed: tuple
    h: tuple
    coords: tuple
    deltas: tuple
    rows: dict
    mirror_axis: dict = field(default_factory=dict)
    relative_h: float = 0.01
    figures: str = ""

    @property
    def operators(self) -> tuple[str, ...]:
        """Operators with printed rows, in the table's order."""
        return tuple(dict.fromkeys(op for op, _, _ in self.rows))

    def row(self, operator: str, coords: str, delta: float) -> PrintedRow | None:
        """The printed row, or None where the paper prints none."""
        return self.rows.get((operator, coords, float(delta)))

    @property
    def relative_index(self) -> int:
        """Index of the level of the relative-error column."""
        return min(range(len(self.h)), key=lambda i: abs(self.h[i] - self.relative_h))


def _rows(coords_or_delta: str, table: dict, *, fixed) -> dict:
    out = {}
    for operator, by_key in table.items():
        for key, (errors, rel_percent, order) in by_key.items():
            c, d = (key, fixed) if coords_or_delta == "coords" else (fixed, key)
            out[(operator, c, float(d))] = PrintedRow(tuple(errors), rel_percent / 100.0, order)
    return out


_TABLE2 = {
    "f": {
        "cartesian": ([9.925e-4, 2.493e-4, 6.234e-5, 1.559e-5], 0.025, 1.99954),
        "cylindrical": ([9.925e-4, 2.493e-4, 6.234e-5, 1.559e-5], 0.025, 1.99954),
        "spherical": ([9.925e-4, 2.493e-4, 6.234e-5, 1.559e-5], 0.025, 1.99954),
    },
    "laplacian": {
        "cartesian": ([4.398e-2, 1.103e-2, 2.759e-3, 6.900e-4], 0.019, 1.99948),
        "cylindrical": ([5.551e-2, 1.424e-2, 3.646e-3, 9.328e-4], 0.025, 1.96667),
        "spherical": ([7.855e-2, 2.077e-2, 5.469e-3, 1.435e-3], 0.038, 1.93023),
    },
    "divergence": {
        "cartesian": ([1.091e-2, 2.728e-3, 6.821e-4, 1.705e-4], 0.046, 2.00021),
        "cylindrical": ([1.425e-2, 3.567e-3, 8.919e-4, 2.230e-4], 0.055, 1.99984),
        "spherical": ([1.985e-2, 4.940e-3, 1.231e-3, 3.072e-4], 0.070, 2.00258),
    },
    "dissipation": {
        "cartesian": ([2.075e+0, 5.212e-1, 1.304e-1, 3.262e-2], 0.359, 1.99912),
        "cylindrical": ([2.286e+0, 5.848e-1, 1.492e-1, 3.794e-2], 0.377, 1.97546),
        "spherical": ([2.806e+0, 7.482e-1, 1.978e-1, 5.199e-2], 0.438, 1.92773),
    },
}

_TABLE4 = {
    "f": {
        "cartesian": ([2.234e-2, 5.792e-3, 2.539e-3, 1.428e-3], 0.597, 2.00045),
        "cylindrical": ([2.234e-2, 5.792e-3, 2.539e-3, 1.428e-3], 0.597, 2.00045),
    },
    "laplacian": {
        "cartesian": ([8.113e-0, 1.169e-0, 4.385e-1, 2.438e-1], 0.296, 2.04049),
        "cylindrical": ([9.461e-0, 1.364e-0, 5.116e-1, 2.893e-1], 0.314, 1.98165),
    },
    "divergence": {
        "cartesian": ([4.829e-1, 1.296e-1, 5.933e-2, 3.340e-2], 0.516, 1.99722),
        "cylindrical": ([5.288e-1, 1.537e-1, 6.184e-2, 3.494e-2], 0.489, 1.98472),
    },
    "curl": {
        "cartesian": ([1.581e-1, 2.929e-2, 1.203e-2, 6.765e-3], 0.233, 2.00097),
        "cylindrical": ([1.581e-1, 2.929e-2, 1.203e-2, 6.765e-3], 0.233, 2.00097),
    },
    "dissipation": {
        "cartesian": ([1.892e-0, 3.649e-1, 1.638e-1, 9.121e-2], 0.369, 2.03519),
        "cylindrical": ([2.137e+0, 6.469e-1, 2.939e-1, 1.664e-1], 0.650, 1.97751),
    },
}

_TABLE6 = {
    "f": {
        2.0: ([1.997e-3, 7.809e-4, 4.999e-4, 3.200e-4], 0.050, 1.99910),
        2.5: ([3.119e-3, 1.220e-3, 7.814e-4, 5.002e-4], 0.078, 1.99907),
    },
    "laplacian": {
        2.0: ([3.888e-2, 1.542e-2, 1.001e-2, 6.486e-3], 0.012, 1.94466),
        2.5: ([5.744e-2, 2.469e-2, 1.593e-2, 1.024e-2], 0.019, 1.98035),
    },
    "gradient": {
        2.0: ([7.582e-3, 3.043e-3, 1.993e-3, 1.276e-3], 0.032, 1.99831),
        2.5: ([9.824e-3, 3.344e-3, 2.168e-3, 1.398e-3], 0.035, 1.96628),
    },
    "divergence": {
        2.0: ([1.197e-1, 4.748e-2, 3.071e-2, 1.966e-2], 0.163, 1.99872),
        2.5: ([1.703e-1, 5.842e-2, 3.233e-2, 2.079e-2], 0.172, 1.97865),
    },
    "curl": {
        2.0: ([7.604e-2, 3.014e-2, 1.950e-2, 1.249e-2], 0.311, 1.99641),
        2.5: ([8.502e-2, 3.308e-2, 2.053e-2, 1.324e-2], 0.327, 1.96575),
    },
    "dissipation": {
        2.0: ([5.363e-1, 2.132e-1, 1.375e-1, 8.809e-2], 0.127, 1.99542),
        2.5: ([7.929e-1, 2.961e-1, 1.788e-1, 1.155e-1], 0.165, 1.95837),
    },
}

#: The paper's three results tables, by dimension.
TABLES: dict[int, PaperTable] = {
    1: PaperTable(
        number=2, parameters=1, dim=1,
        h_printed=("0.02", "0.01", "0.005", "0.0025"), h=(0.02, 0.01, 0.005, 0.0025),
        coords=("cartesian", "cylindrical", "spherical"), deltas=(1.0,),
        rows=_rows("coords", _TABLE2, fixed=1.0),
        mirror_axis={"cartesian": True, "cylindrical": True, "spherical": True},
        figures="Figs. 1-4",
    ),
    2: PaperTable(
        number=4, parameters=3, dim=2,
        h_printed=("0.02", "0.01", "0.0067", "0.005"), h=(0.02, 0.01, 1.0 / 150.0, 0.005),
        coords=("cartesian", "cylindrical"), deltas=(1.5,),
        rows=_rows("coords", _TABLE4, fixed=1.5),
        mirror_axis={"cartesian": False, "cylindrical": True},
        figures="Figs. 5-7",
    ),
    3: PaperTable(
        number=6, parameters=5, dim=3,
        h_printed=("0.02", "0.0125", "0.01", "0.008"), h=(0.02, 0.0125, 0.01, 0.008),
        coords=("cartesian",), deltas=(2.0, 2.5),
        rows=_rows("delta", _TABLE6, fixed="cartesian"),
        mirror_axis={"cartesian": False},
        figures="Figs. 8-9",
    ),
}


def get_table(dim: int) -> PaperTable:
    """The paper's results table of the ``dim``-dimensional model.

    Examples
    --------
    >>> t = get_table(1)
    >>> t.number, t.row("laplacian", "cartesian", 1.0).errors[0]
    (2, 0.04398)
    """
    if dim not in TABLES:
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
    return TABLES[dim]
