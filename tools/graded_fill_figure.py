"""docs/figures/graded-fill.png: a graded fill with its boundary normals (docs/geometry.md).

The unit disc minus a square hole, at a spacing graded 4x from left to right; the close
up shows a corner of the hole, its particle and the bisector normal there.

Run: python tools/graded_fill_figure.py [output path]
"""

from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sparse_meshfree import fill
from sparse_meshfree.geometry import Ball, Box, plot_fill


def main(path: str = "docs/figures/graded-fill.png") -> None:
    domain = Ball([0.0, 0.0], 1.0) - Box([0.1, -0.25], [0.5, 0.25])
    h0 = 1.0 / 48

    def spacing(x):
        return h0 * (1.0 + 1.5 * (x[:, 0] + 1.0))

    p = fill(domain, spacing, seed=0)
    corner = np.array([0.1, 0.25])
    plot_fill(p, path, zoom=(corner, 0.2),
              title="fill(Ball([0, 0], 1) - Box([0.1, -0.25], [0.5, 0.25]), s), "
                    "s = h0 (1 + 1.5 (x + 1)), h0 = 1/48")
    print(f"wrote {path}: {p.n} particles")


if __name__ == "__main__":
    main(*sys.argv[1:])
