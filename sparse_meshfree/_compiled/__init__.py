"""Compiled (numba), multi-core hot loops: neighbour search, assembly, products.

Work in progress (issue 13).
"""
