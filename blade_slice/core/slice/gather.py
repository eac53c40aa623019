"""Gathering rows of arrays by mask or index table, and unique values, the way the slicer needs it fastest."""

from __future__ import annotations

import numpy as np


def rows(data: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The rows of `data` where `mask` is set.

    numpy selects single values by mask far faster than rows, so rows of 4 or
    8 bytes (UVs, edges) are selected as one integer each.
    """
    if data.ndim == 2 and data.flags.c_contiguous and data.itemsize * data.shape[1] in (4, 8):
        as_int = data.view(np.int32 if data.itemsize * data.shape[1] == 4 else np.int64).reshape(-1)
        return as_int[mask].view(data.dtype).reshape(-1, data.shape[1])
    return data[mask] if data.ndim == 1 else np.compress(mask, data, axis=0)


def mapped(table: np.ndarray, parts: list[np.ndarray], tail: np.ndarray | None = None) -> np.ndarray:
    """`table[part]` of each part laid end to end (then `tail` as it is), with no copy in between."""
    shape = parts[0].shape[1:]
    total = sum(len(part) for part in parts) + (0 if tail is None else len(tail))
    out = np.empty((total,) + shape, dtype=table.dtype)
    start = 0
    for part in parts:
        # The indices are valid by construction; "clip" skips numpy's bounds check, which halves the time.
        table.take(part, axis=0, out=out[start : start + len(part)], mode="clip")
        start += len(part)
    if tail is not None:
        out[start:] = tail.reshape((-1,) + shape)
    return out


def ranks(mask: np.ndarray) -> np.ndarray:
    """Each kept element's index among the kept ones; entries of dropped ones are undefined.

    Scattering a range onto the kept indices is several times faster than a
    cumulative sum over the whole mask.
    """
    kept = mask.nonzero()[0]
    out = np.empty(len(mask), dtype=np.int32)
    out[kept] = np.arange(len(kept), dtype=np.int32)
    return out


def sorted_unique(values: np.ndarray) -> np.ndarray:
    """`np.unique` of 1-D `values` without its wrapper, which costs more than a cut's few hundred values."""
    ordered = np.sort(values)
    if len(ordered) < 2:
        return ordered
    first = np.empty(len(ordered), dtype=bool)
    first[0] = True
    np.not_equal(ordered[1:], ordered[:-1], out=first[1:])
    return ordered[first]


def unique_inverse(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`np.unique(values, return_inverse=True)` of 1-D `values`, the inverse 1-D, without the wrapper."""
    order = values.argsort()
    ordered = values[order]
    first = np.empty(len(ordered), dtype=bool)
    first[:1] = True
    np.not_equal(ordered[1:], ordered[:-1], out=first[1:])
    inverse = np.empty(len(values), dtype=np.intp)
    inverse[order] = first.cumsum() - 1
    return ordered[first], inverse
