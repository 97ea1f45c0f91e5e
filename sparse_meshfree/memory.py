"""Memory of an assembly, known before it runs, and a budget that stops it early.

Every array an assembly keeps has a size fixed by the neighbour counts: the
pattern (``indptr``, ``indices``, targets and self positions), and for each
operator its entries (``nnz`` per block times the dtype's size) and, for block
operators, its own index arrays. :func:`estimate_memory` adds these up, with
the temporaries of the search and of the compiled assembly pass (its packed
particles, per-row flags and each thread's scratch of one row), so that
:class:`~sparse_meshfree.Operators` can raise :class:`MemoryBudgetError` before
allocating anything that would not fit (``memory_budget=``).

Examples
--------
>>> est = estimate_memory(n_pairs=93_000_000, n_targets=1_000_000, n_columns=1_191_016,
...                       dim=3, names=["laplacian"])
>>> round(est.operators[0].nbytes / 2**30, 2)   # entries (indices shared with the pattern)
0.69
>>> est.pattern_bytes // 2**20
366
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .assembly import DEFAULT_BLOCK_PAIRS, workspace_bytes
from .neighbours import index_dtype
from .registry import get_operator

__all__ = ["USABLE_FRACTION", "MemoryBudgetError", "MemoryEstimate", "OperatorMemory",
           "available_memory", "check_available", "estimate_memory", "format_bytes",
           "lattice_pairs_per_row", "operator_blocks", "parse_bytes"]


class MemoryBudgetError(MemoryError):
    """Raised before an allocation that would not fit: over ``memory_budget``, or over what
    the machine has available (:func:`available_memory`)."""


#: Where :func:`available_memory` reads (module attributes, so tests can point them elsewhere).
MEMINFO = Path("/proc/meminfo")
CGROUP_FILES = (  # (limit, usage): cgroup v2, then v1
    (Path("/sys/fs/cgroup/memory.max"), Path("/sys/fs/cgroup/memory.current")),
    (Path("/sys/fs/cgroup/memory/memory.limit_in_bytes"),
     Path("/sys/fs/cgroup/memory/memory.usage_in_bytes")),
)


def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def available_memory() -> tuple[int, str] | None:
    """Bytes the machine can give this process now, and where that figure comes from.

    ``MemAvailable`` of ``/proc/meminfo`` (the kernel's estimate of what can be
    allocated without swapping), lowered to the control group's limit minus its usage
    where a limit is set (containers). None where neither is known (non-Linux).

    Returns
    -------
    (int, str) or None
        Bytes and a description of the source, e.g. ``"MemAvailable of /proc/meminfo"``.
    """
    found = None
    try:
        for line in MEMINFO.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                found = (int(line.split()[1]) * 1024, f"MemAvailable of {MEMINFO}")
                break
    except (OSError, ValueError, IndexError):
        pass
    for limit_file, usage_file in CGROUP_FILES:
        limit, usage = _read_int(limit_file), _read_int(usage_file)
        if limit is None or usage is None or limit >= 2**60:
            continue
        free = max(limit - usage, 0)
        if found is None or free < found[0]:
            found = (free, f"the control group's limit minus its usage ({limit_file})")
        break
    return found


#: The part of :func:`available_memory` a step may plan to use: the estimates leave out the
#: interpreter and libraries (about 0.15 GB), and what is available changes while a long
#: assembly runs. A request of 22.7 GiB with 22.8 GiB available (45,000 points at
#: delta = 3000) ran for minutes, then failed; it is refused at once.
USABLE_FRACTION = 0.9


def check_available(nbytes: int, what: str, hint: str = "") -> None:
    """Raise :class:`MemoryBudgetError` if ``nbytes`` exceed ``USABLE_FRACTION`` of
    :func:`available_memory`.

    Parameters
    ----------
    nbytes : int
        What the next step would allocate (an estimate).
    what : str
        The step, for the message (``"assembling laplacian"``).
    hint : str, optional
        What to do instead, appended to the message.
    """
    avail = available_memory()
    if avail is None or nbytes <= USABLE_FRACTION * avail[0]:
        return
    raise MemoryBudgetError(
        f"{what} would need about {format_bytes(nbytes)}, but the machine has "
        f"{format_bytes(avail[0])} available ({avail[1]}; at most "
        f"{USABLE_FRACTION:.0%} of it is used)" + (f"; {hint}" if hint else ""))


def lattice_pairs_per_row(dim: int, radius_cells: float) -> float:
    """Neighbours of an interior point of a lattice (self included) within ``radius_cells``.

    Exact (lattice points strictly inside the ball) up to a radius of 40 cells, the
    ball's volume beyond.

    Parameters
    ----------
    dim : int
    radius_cells : float
        Support radius over the spacing.

    Returns
    -------
    float

    Examples
    --------
    >>> lattice_pairs_per_row(3, 3.0), lattice_pairs_per_row(1, 2.0)
    (93.0, 3.0)
    """
    r = float(radius_cells)
    if r <= 40:
        k = np.arange(-math.floor(r), math.floor(r) + 1, dtype=float) ** 2
        total = k
        for _ in range(dim - 1):
            total = np.add.outer(total, k)
        return float(np.count_nonzero(total < r * r * (1 - 1e-12)))
    return {1: 2.0 * r, 2: math.pi * r**2, 3: 4.0 / 3.0 * math.pi * r**3}[dim]


def operator_blocks(name: str, dim: int) -> tuple[int, int, int]:
    """Block structure of an operator: ``(block rows, block columns, blocks present)``.

    From the operator's declaration (:mod:`~sparse_meshfree.registry`).

    Parameters
    ----------
    name : str
        Operator name (``"dissipation"`` is the Laplacian's pattern).
    dim : int
        Number of coordinates d.

    Returns
    -------
    tuple of int

    Examples
    --------
    >>> operator_blocks("curl", 3), operator_blocks("divergence", 2)
    ((3, 3, 6), (1, 2, 2))
    """
    return get_operator(name).blocks(dim)


@dataclass(frozen=True)
class OperatorMemory:
    """Bytes one assembled operator holds.

    Attributes
    ----------
    name : str
    shape : tuple of int
    nnz : int
        Stored entries.
    data_bytes : int
        Its entries.
    index_bytes : int
        Its own ``indices`` and ``indptr`` (0 when it shares the pattern's).
    """

    name: str
    shape: tuple[int, int]
    nnz: int
    data_bytes: int
    index_bytes: int

    @property
    def nbytes(self) -> int:
        """``data_bytes + index_bytes``."""
        return self.data_bytes + self.index_bytes


@dataclass(frozen=True)
class MemoryEstimate:
    """What assembling some operators of one particle set holds in memory.

    Attributes
    ----------
    n_pairs : int
        Pairs of the neighbour pattern (self pairs included).
    exact : bool
        False when ``n_pairs`` is a sampled estimate (the search has not run).
    pattern_bytes : int
        The pattern's arrays (the single-block operators share its indices).
    operators : tuple of OperatorMemory
    workspace_bytes : int
        Temporaries of one assembly block, or of the search if larger.
    """

    n_pairs: int
    exact: bool
    pattern_bytes: int
    operators: tuple[OperatorMemory, ...] = field(default=())
    workspace_bytes: int = 0

    @property
    def operator_bytes(self) -> int:
        """Bytes of every listed operator."""
        return sum(op.nbytes for op in self.operators)

    @property
    def total(self) -> int:
        """Peak bytes: pattern, operators and workspace."""
        return self.pattern_bytes + self.operator_bytes + self.workspace_bytes

    def table(self) -> str:
        """A plain-text table, one line per item.

        Returns
        -------
        str
        """
        kind = "exact" if self.exact else "estimated"
        lines = [f"{'item':<16}{'nnz':>14}{'bytes':>12}",
                 f"{'pattern':<16}{self.n_pairs:>14,}{format_bytes(self.pattern_bytes):>12}"]
        lines += [f"{op.name:<16}{op.nnz:>14,}{format_bytes(op.nbytes):>12}"
                  for op in self.operators]
        lines.append(f"{'workspace':<16}{'':>14}{format_bytes(self.workspace_bytes):>12}")
        lines.append(f"{'total':<16}{'':>14}{format_bytes(self.total):>12}  ({kind} pair count)")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()


def estimate_memory(*, n_pairs: int, n_targets: int, n_columns: int, dim: int, names=(),
                    dtype=np.float64, exact: bool = True,
                    max_block_pairs: int = DEFAULT_BLOCK_PAIRS, search_bytes: int = 0,
                    max_count: int | None = None, first_order: bool = False,
                    degree: int = 0) -> MemoryEstimate:
    """Bytes of the pattern and of the operators ``names``, from the pair count.

    Parameters
    ----------
    n_pairs : int
        Pairs of the neighbour pattern (``sum`` of the neighbour counts).
    n_targets, n_columns : int
        ``M`` (rows) and ``N`` (particles).
    dim : int
        Number of coordinates d.
    names : iterable of str, optional
        Operators (``"dissipation"`` counts one matrix ``D(lam)`` beside the
        Laplacian it is made from).
    dtype : numpy dtype, optional
        Entry type.
    exact : bool, optional
        Whether ``n_pairs`` is exact (reported).
    max_block_pairs : int, optional
        Pairs per chunk of rows of the assembly (its chunk flags are counted).
    search_bytes : int, optional
        Temporaries of the neighbour search (the workspace is the larger of the two).
    max_count : int, optional
        Most neighbours of a row (sizes each thread's scratch); default twice the
        mean plus 64.
    first_order : bool, optional
        ``correction >= 1`` (per-row condition numbers and fallback flags).
    degree : int, optional
        ``correction >= 2``: its largest polynomial degree (per-thread scratch).

    Returns
    -------
    MemoryEstimate
    """
    itemsize = np.dtype(dtype).itemsize
    m, n = int(n_targets), int(n_columns)
    it = np.dtype(index_dtype(n_pairs, n)).itemsize
    pattern_bytes = (m + 1) * it + n_pairs * it + 2 * m * it
    ops = []
    for name in dict.fromkeys(names):
        piece = get_operator(name).piece
        if piece is not None:  # a one-pass product of its piece's (pattern-shaped) matrix
            if piece not in names:
                ops.append(OperatorMemory(piece, (m, n), n_pairs, n_pairs * itemsize, 0))
            ops.append(OperatorMemory(name, (m, n), n_pairs, n_pairs * itemsize, 0))
            continue
        br, bc, nb = operator_blocks(name, dim)
        nnz = nb * n_pairs
        if nb == 1:
            index_bytes = 0  # shares the pattern's arrays
        else:
            oit = np.dtype(index_dtype(nnz, bc * n)).itemsize
            index_bytes = nnz * oit + (br * m + 1) * oit
        ops.append(OperatorMemory(name, (br * m, bc * n), nnz, nnz * itemsize, index_bytes))
    if max_count is None:
        max_count = 2 * int(n_pairs) // max(m, 1) + 64
    work = workspace_bytes(n, m, max_count, dim, first_order=first_order, degree=degree) \
        + 48 * (int(n_pairs) // max(int(max_block_pairs), 1) + 1)
    return MemoryEstimate(n_pairs=int(n_pairs), exact=bool(exact), pattern_bytes=pattern_bytes,
                          operators=tuple(ops), workspace_bytes=max(work, int(search_bytes)))


_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "m": 1e6, "mb": 1e6, "g": 1e9, "gb": 1e9,
          "t": 1e12, "tb": 1e12, "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}


def parse_bytes(value) -> int:
    """A byte count from a number or a string such as ``"8 GiB"`` or ``"500MB"``.

    Parameters
    ----------
    value : int, float or str

    Returns
    -------
    int

    Examples
    --------
    >>> parse_bytes("8 GiB"), parse_bytes("1.5GB"), parse_bytes(4096)
    (8589934592, 1500000000, 4096)
    """
    if isinstance(value, bool):
        raise TypeError(f"memory_budget must be a byte count or a string like '8 GiB', got "
                        f"{value!r}")
    if isinstance(value, str):
        match = re.fullmatch(r"\s*([0-9.eE+]+)\s*([A-Za-z]*)\s*", value)
        unit = match.group(2).lower() if match else None
        if match is None or unit not in _UNITS:
            raise ValueError(f"memory_budget={value!r} is not a byte count like '8 GiB', "
                             f"'500 MB' or 4e9")
        try:
            number = float(match.group(1))
        except ValueError:
            raise ValueError(f"memory_budget={value!r} is not a byte count like '8 GiB'") \
                from None
        value = number * _UNITS[unit]
    if not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"memory_budget must be a byte count or a string like '8 GiB', got "
                        f"{type(value).__name__}: {value!r}")
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"memory_budget must be finite and > 0, got {value!r}")
    return int(value)


def format_bytes(n: float) -> str:
    """``n`` bytes in binary units (``"1.04 GiB"``).

    Examples
    --------
    >>> format_bytes(3 * 2**20)
    '3.00 MiB'
    """
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if abs(n) >= size:
            return f"{n / size:.2f} {unit}"
    return f"{int(n)} B"
