"""Array copies for numba kernels written as loops.

A slice assignment from an array (``b[:n] = a``) makes numba compile its shape-mismatch error
message (string formatting of the shapes): seconds of compiling per first use in a process, for
a check these copies do not need (the sizes are the caller's)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def copy_rows(dst: np.ndarray, src: np.ndarray, n: int) -> None:
    """dst[:n, :] = src[:n, :] for 2-D arrays of the same width."""
    for i in range(n):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]
