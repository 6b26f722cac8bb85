"""A binary min-heap over parallel numpy arrays, for numba kernels (grows by doubling)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def heap_push(keys: np.ndarray, items: np.ndarray, size: int, key: float, item: int):
    """Push (key, item); returns (keys, items, size), the arrays possibly reallocated."""
    if size == keys.shape[0]:
        new_keys = np.empty(2 * size, dtype=keys.dtype)
        new_items = np.empty(2 * size, dtype=items.dtype)
        for j in range(size):  # a loop: a slice assignment compiles its error message for seconds
            new_keys[j] = keys[j]
            new_items[j] = items[j]
        keys, items = new_keys, new_items
    i = size
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= key:
            break
        keys[i] = keys[parent]
        items[i] = items[parent]
        i = parent
    keys[i] = key
    items[i] = item
    return keys, items, size + 1


@njit(cache=True, nogil=True)
def heap_pop(keys: np.ndarray, items: np.ndarray, size: int):
    """Pop the smallest; returns (key, item, new_size). ``size`` must be > 0."""
    top_key = keys[0]
    top_item = items[0]
    size -= 1
    if size > 0:
        key = keys[size]
        item = items[size]
        i = 0
        while True:
            child = 2 * i + 1
            if child >= size:
                break
            if child + 1 < size and keys[child + 1] < keys[child]:
                child += 1
            if keys[child] >= key:
                break
            keys[i] = keys[child]
            items[i] = items[child]
            i = child
        keys[i] = key
        items[i] = item
    return top_key, top_item, size
