"""The numbers a cut gives the vertices and edges it makes, after the mesh's own.

Extended vertices: the mesh's V vertices, then one per crossed edge (crossing k is V + k).
Extended edges: the mesh's E edges; then each crossed edge's half at its first vertex (E + k) and
at its second (E + K + k); then the chords the plane draws through the crossed faces (E + 2K + j).
A cap face's edge is an extended edge (>= 0) or one of the cap's new edges, -1 - k being its k-th.
Every function takes and returns arrays (or ints) as they are: no loop over ids.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np

# An id or an array of them: each function maps ints to ints and arrays to arrays.
Ids = TypeVar("Ids", int, np.ndarray)


@dataclass(frozen=True)
class ExtendedVertices:
    V: int  # mesh vertices; crossing k follows them

    def crossing(self, k: Ids) -> Ids:
        return self.V + k

    def is_crossing(self, ids: Ids) -> Ids:
        return ids >= self.V

    def crossing_index(self, ids: Ids) -> Ids:
        return ids - self.V


@dataclass(frozen=True)
class ExtendedEdges:
    E: int  # mesh edges
    K: int  # crossed edges

    @property
    def first_chord(self) -> int:
        return self.E + 2 * self.K

    def first_half(self, k: Ids) -> Ids:
        """The half of crossed edge k at its first vertex."""
        return self.E + k

    def second_half(self, k: Ids) -> Ids:
        return self.E + self.K + k

    def half_at(self, k: np.ndarray, at_first: np.ndarray) -> np.ndarray:
        """The half of crossed edge k at its first vertex where `at_first`, else at its second."""
        return self.E + k + np.where(at_first, 0, self.K)

    def chord(self, j: Ids) -> Ids:
        return self.first_chord + j

    def is_mesh_edge(self, ids: Ids) -> Ids:
        return ids < self.E

    def is_chord(self, ids: Ids) -> Ids:
        return ids >= self.first_chord

    def chord_index(self, ids: Ids) -> Ids:
        return ids - self.first_chord


def new_cap_edge(k: Ids) -> Ids:
    """The id of a cap's k-th new edge."""
    return -1 - k


def is_new_cap_edge(ids: Ids) -> Ids:
    return ids < 0


def new_cap_edge_index(ids: Ids) -> Ids:
    return -1 - ids


def cap_edges_in_half(ids: np.ndarray, edge_map: np.ndarray, kept_edges: int) -> np.ndarray:
    """Cap face edges as edges of their half: an extended edge where `edge_map` puts it, a new edge after
    the `kept_edges` extended edges the half keeps."""
    new = is_new_cap_edge(ids)
    return np.where(new, kept_edges + new_cap_edge_index(ids), edge_map[np.where(new, 0, ids)])
