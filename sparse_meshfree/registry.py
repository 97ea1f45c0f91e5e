"""The paper's operators, each declared once.

An :class:`OperatorSpec` says everything the rest of the library derives
about an operator: its equation, the rank of the field it acts on and of its
result, its block structure in ``d`` dimensions (hence its shape and memory),
the compiled row writer that computes its entries (one small function of
:mod:`sparse_meshfree._compiled.writers`, for every correction and coordinate
system), and whether it takes a parameter field. The assembler
(:mod:`~sparse_meshfree.assembly`), :class:`~sparse_meshfree.Operators`
(``expected_shape``, ``apply``), the memory estimate (:mod:`~sparse_meshfree.memory`),
the scene schema and the verification code all read :data:`OPERATORS`; adding
an operator is one entry here, its row writer (and its call and output slot in
the row pass, :mod:`sparse_meshfree._compiled.rows`: compiled code cannot look a
function up in a table), and its tests.

Fields are stacked component-major: a vector field ``V`` of shape ``(N, d)``
enters a block operator as ``V.T.ravel()`` (``(d*N,)``), and a result with
``c`` components comes out as ``(c*M,)`` (:mod:`~sparse_meshfree.fields`).

Examples
--------
>>> OPERATORS["divergence"].shape(2, 10, 30)
(10, 60)
>>> OPERATORS["curl"].components(3), OPERATORS["curl"].input_rank
(3, 1)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ._compiled import writers
from .fields import split_components, stack_components

__all__ = ["OPERATORS", "OPERATOR_NAMES", "SCHEMES", "OperatorSpec", "curl_components",
           "get_operator", "levi_civita"]

#: Writer schemes (named by :attr:`~sparse_meshfree.correction.Correction.scheme`): a row
#: writer gets the scheme and takes the formulas of Eqs. 4-9 (``"paper"``) or the exact
#: metric and the consistent Laplacian (``"consistent"``).
SCHEMES = ("paper", "consistent")


def curl_components(dim: int) -> int:
    """Number of curl components: 1 in 2D (the out-of-plane one), 3 in 3D."""
    if dim == 2:
        return 1
    if dim == 3:
        return 3
    raise ValueError(f"the curl needs 2 or 3 coordinates, got points of dimension {dim}")


def levi_civita(dim: int) -> list[tuple[int, int, int, int]]:
    """Entries ``(c, a, b, eps_cab)`` of the cross product (``c`` indexes the output).

    Examples
    --------
    >>> levi_civita(2)
    [(0, 0, 1, 1), (0, 1, 0, -1)]
    """
    if dim == 2:  # out-of-plane component: a_1 g_2 - a_2 g_1
        return [(0, 0, 1, 1), (0, 1, 0, -1)]
    out = []
    for c in range(curl_components(dim)):
        a, b = (c + 1) % 3, (c + 2) % 3
        out += [(c, a, b, 1), (c, b, a, -1)]
    return out


def _scalar(dim: int) -> np.ndarray:
    return np.ones((1, 1), dtype=bool)


def _gradient(dim: int) -> np.ndarray:
    return np.ones((dim, 1), dtype=bool)


def _divergence(dim: int) -> np.ndarray:
    return np.ones((1, dim), dtype=bool)


def _curl(dim: int) -> np.ndarray:
    present = np.zeros((curl_components(dim), dim), dtype=bool)
    for c, a, _, _ in levi_civita(dim):
        present[c, a] = True
    return present


@dataclass(frozen=True)
class OperatorSpec:
    """One operator of the paper.

    Attributes
    ----------
    name : str
    equation : str
        Where the paper defines it, e.g. ``"Eq. 5"``.
    formula : str
        Its kernel estimate, as text.
    input_rank, output_rank : int
        0 for a scalar field (``(N,)`` in, ``(M,)`` out), 1 for a vector
        field (``(N, d)`` in, ``(M, c)`` out).
    present : callable
        ``present(d)``: the ``(R, C)`` bool mask of its nonzero blocks in ``d``
        dimensions, each block an ``(M, N)`` matrix on the neighbour pattern.
    writer : callable or None
        Its compiled row writer, ``writer(out, nnz, row, prm)`` (``None`` for an
        operator assembled as another's matrix, see ``piece``).
    system : str or None
        The corrected quantity of a row its writer reads: ``"interpolation"``
        (``b_j W^R_ij``), ``"gradient"`` (``b_j grad_i W^R_ij``) or ``"laplacian"``
        (the Laplacian's pair weights), the correction system that gives it.
    order : int
        Its derivative order: 0 (interpolation), 1 (gradient, curl, divergence), 2
        (Laplacian, dissipation); an error scales like ``h^(p + 1 - order)`` for a scheme
        exact for degree ``p``.
    dims : tuple of int
        Dimensions in which it exists.
    parameter : str or None
        Name of the field it is parameterised by (``"lam"`` for the dissipation).
    piece : str or None
        The operator whose matrix is assembled for it (the dissipation is a
        one-pass product of the Laplacian's entries, see
        :meth:`~sparse_meshfree.Operators.dissipation`).
    """

    name: str
    equation: str
    formula: str
    input_rank: int
    output_rank: int
    present: Callable[[int], np.ndarray] = field(repr=False)
    writer: Callable | None = field(default=None, repr=False)
    system: str | None = None
    order: int = 0
    dims: tuple = (1, 2, 3)
    parameter: str | None = None
    piece: str | None = None

    def check_dim(self, dim: int) -> None:
        """Raise ``ValueError`` if the operator does not exist in ``dim`` dimensions."""
        if dim not in self.dims:
            raise ValueError(f"the {self.name} needs {' or '.join(map(str, self.dims))} "
                             f"coordinates, got points of dimension {dim}")

    def blocks(self, dim: int) -> tuple[int, int, int]:
        """``(block rows R, block columns C, blocks present)`` in ``dim`` dimensions."""
        self.check_dim(dim)
        mask = self.present(dim)
        return mask.shape[0], mask.shape[1], int(mask.sum())

    def components(self, dim: int) -> int:
        """Components of the result: ``R`` (1 for a scalar result)."""
        return self.blocks(dim)[0]

    def shape(self, dim: int, n_targets: int, n_particles: int) -> tuple[int, int]:
        """Matrix shape ``(R*M, C*N)``."""
        r, c, _ = self.blocks(dim)
        return (r * n_targets, c * n_particles)

    def apply(self, matrix, field: np.ndarray, dim: int) -> np.ndarray:
        """This operator's assembled ``matrix`` applied to ``field``, in field layout.

        The one place where fields are stacked for a block operator and results
        split into components (:meth:`~sparse_meshfree.Operators.apply` calls it
        with the matrix it assembled).

        Parameters
        ----------
        matrix : (R*M, C*N) sparse matrix
        field : (N,) or (N, d) float array
            Scalar field for ``input_rank == 0``, vector field (one row per
            particle) for ``input_rank == 1``.
        dim : int
            Number of coordinates d.

        Returns
        -------
        (M,) or (M, R) float array
            ``(M,)`` for ``output_rank == 0``.
        """
        field = np.asarray(field)
        want = (matrix.shape[1],) if self.input_rank == 0 else (matrix.shape[1] // dim, dim)
        if field.shape != want:
            kind = "vector" if self.input_rank else "scalar"
            raise ValueError(f"the {self.name} acts on a {kind} field of shape {want}, got "
                             f"shape {field.shape}")
        out = matrix @ (stack_components(field) if self.input_rank else field)
        return split_components(out, self.components(dim)) if self.output_rank else out


#: Every operator, in the paper's order.
OPERATORS: dict[str, OperatorSpec] = {spec.name: spec for spec in (
    OperatorSpec("interpolation", "Eq. 4", "<f>_i = sum_j b_j f_j W^R_ij", 0, 0, _scalar,
                 writers.write_interpolation, "interpolation"),
    OperatorSpec("gradient", "Eq. 5", "<grad f>_i = sum_j b_j f_j grad_i W^R_ij", 0, 1,
                 _gradient, writers.write_gradient, "gradient", 1),
    OperatorSpec("curl", "Eq. 6", "<curl V>_i = sum_j b_j (V_i - V_j) x grad_i W^R_ij", 1, 1,
                 _curl, writers.write_curl, "gradient", 1, dims=(2, 3)),
    OperatorSpec("divergence", "Eq. 7",
                 "<div V>_i = sum_j b_j [2Omega_ij : V_j - V_i] . grad_i W^R_ij", 1, 0,
                 _divergence, writers.write_divergence, "gradient", 1),
    OperatorSpec("laplacian", "Eq. 8",
                 "<Lap f>_i = sum_j 2 b_j (f_i - f_j) 1Omega_ij (r_ij . grad_i W^R_ij) / r_ij^2",
                 0, 0, _scalar, writers.write_laplacian, "laplacian", 2),
    OperatorSpec("dissipation", "Eq. 9",
                 "<div(lam grad phi)>_i = sum_j b_j (lam_i + lam_j)(phi_i - phi_j) K'_ij", 0, 0,
                 _scalar, system="laplacian", order=2, parameter="lam",
                 piece="laplacian"),
)}

#: Operator names, in the paper's order.
OPERATOR_NAMES = tuple(OPERATORS)


def get_operator(name) -> OperatorSpec:
    """The :class:`OperatorSpec` of ``name``; ``ValueError`` naming the choices otherwise.

    Examples
    --------
    >>> get_operator("laplacian").equation
    'Eq. 8'
    """
    if not isinstance(name, str) or name not in OPERATORS:
        raise ValueError(f"unknown operator {name!r}; choose from {list(OPERATOR_NAMES)}")
    return OPERATORS[name]
