"""Gathering rows of arrays by index or index table, and unique values, the way the slicer needs it fastest."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Picked:
    """Elements picked from arrays of them by index, gathered straight into their place in the result.

    numpy gathers by an index of its own integer type (intp) several times faster than it selects by a
    mask or converts another index type, so a half picks its elements once and gathers every array by that
    index. `per` elements go with each index: the corners of a mesh whose faces all have `per` corners are
    picked by face.
    """

    index: np.ndarray  # intp
    per: int = 1
    # Elements (intp) picked one by one after the runs of `per`: the corners of the faces after a leading run of
    # triangles, whose own corners are picked by face.
    tail: np.ndarray | None = None

    @classmethod
    def of(cls, mask: np.ndarray, per: int = 1) -> Picked:
        return cls(mask.nonzero()[0], per)

    @property
    def count(self) -> int:
        return len(self.index) * self.per + (0 if self.tail is None else len(self.tail))

    def joined(self, data: np.ndarray, *tails: np.ndarray, zeros: int = 0) -> np.ndarray:
        """The picked elements of `data` (rows of a 2-D array), then each of `tails`, then `zeros` rows of zeros
        (elements that have no source, as Blender fills them), in one array."""
        shape = data.shape[1:]
        count = self.count
        out = np.empty((count + sum(map(len, tails)) + zeros,) + shape, dtype=data.dtype)
        self.take(data, out[:count])
        start = count
        for tail in tails:
            out[start : start + len(tail)] = tail
            start += len(tail)
        if zeros:
            out[start:] = 0
        return out

    def take(self, data: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The picked elements of `data`, into `out` when given."""
        if out is None:
            out = np.empty((self.count,) + data.shape[1:], dtype=data.dtype)
        # The indices are valid by construction; "clip" skips numpy's bounds check and its copy of `out`.
        if self.per == 1:
            data.take(self.index, axis=0, out=out, mode="clip")
            return out
        shape = (-1, self.per) + data.shape[1:]
        runs = len(self.index) * self.per
        whole_runs = data[: len(data) - len(data) % self.per]  # a mesh of larger faces too has corners beyond
        whole_runs.reshape(shape).take(self.index, axis=0, out=out[:runs].reshape(shape), mode="clip")
        if self.tail is not None:
            data.take(self.tail, axis=0, out=out[runs:], mode="clip")
        return out


# Indices converted to intp at a time. numpy converts a whole index of another type before it gathers, and a
# converted index of a big mesh is fresh memory, whose pages cost ~1.5 us each on first touch (docs/speed.md):
# a block's conversion reuses the same few pages, and stays in cache.
_BLOCK = 1 << 15


def lookup(table: np.ndarray, index: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """`table[index]` (rows of `table` for a 2-D one), into `out` when given, for valid indices of any integer type."""
    if out is None:
        out = np.empty(index.shape + table.shape[1:], dtype=table.dtype)
    if index.dtype == np.intp or len(index) <= _BLOCK:
        # "clip" skips numpy's bounds check, which halves the time, and its copy of `out`.
        table.take(index, axis=0, out=out, mode="clip")
        return out
    for start in range(0, len(index), _BLOCK):
        table.take(index[start : start + _BLOCK], axis=0, out=out[start : start + _BLOCK], mode="clip")
    return out


def mapped(table: np.ndarray, parts: list[np.ndarray], tail: np.ndarray | None = None) -> np.ndarray:
    """`table[part]` of each part laid end to end (then `tail` as it is), with no copy in between."""
    shape = parts[0].shape[1:]
    total = sum(map(len, parts)) + (0 if tail is None else len(tail))
    out = np.empty((total,) + shape, dtype=table.dtype)
    start = 0
    for part in parts:
        lookup(table, part, out[start : start + len(part)])
        start += len(part)
    if tail is not None:
        out[start:] = tail.reshape((-1,) + shape)
    return out


def columns(*values: np.ndarray) -> np.ndarray:
    """The 1-D `values` as the columns of one (n, k) array, without `np.column_stack`'s wrapper."""
    out = np.empty((len(values[0]), len(values)), dtype=np.result_type(*values))
    for k, column in enumerate(values):
        out[:, k] = column
    return out


def ranked(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The indices (intp) of the set entries of `mask`, and per entry its index among them (int32; undefined
    where unset).

    Scattering a range onto the kept indices is several times faster than a
    cumulative sum over the whole mask.
    """
    kept = mask.nonzero()[0]
    out = np.empty(len(mask), dtype=np.int32)
    out[kept] = np.arange(len(kept), dtype=np.int32)
    return kept, out


def sorted_unique(values: np.ndarray) -> np.ndarray:
    """`np.unique` of 1-D `values` without its wrapper, which costs more than a cut's few hundred values."""
    ordered = values.copy()
    ordered.sort()  # `np.sort` is this copy and sort behind a wrapper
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
