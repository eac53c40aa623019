"""The cap builder on its own: outlines given as a half's edges on the plane, caps checked face by face."""

import numpy as np
import pytest

from blade_slice.core.slice.cap import OnPlaneEdges, build_caps
from blade_slice.core.slice.loops import signed_area


def square(lo, hi):
    return np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], float)


def on_plane_edges(outlines, nodes_of=None):
    """The side's edges around cap outlines given as counter-clockwise (or, for holes, clockwise) vertex
    lists with the cap on their left: the side runs them the other way."""
    start, end = [], []
    for outline in outlines:
        outline = np.asarray(outline)
        start.append(np.roll(outline, -1))
        end.append(outline)
    start, end = np.concatenate(start), np.concatenate(end)
    nodes = (lambda v: v) if nodes_of is None else (lambda v: np.asarray(nodes_of)[v])
    return OnPlaneEdges(
        start=start,
        end=end,
        edge=np.arange(len(start)),
        end_corner=np.arange(len(start)),
        end_crossing=np.zeros(len(start), bool),
        start_node=nodes(start),
        end_node=nodes(end),
    )


def cap_polygons(caps, xy):
    return [xy[caps.vertices[caps.offsets[k] : caps.offsets[k + 1]]] for k in range(caps.count)]


def signed_cap_area(caps, xy):
    return sum(signed_area(p) for p in cap_polygons(caps, xy))


def every_edge_used_once(caps, edges):
    """The cap uses each outline edge once, the other way round from the side, and each new edge twice."""
    ids, counts = np.unique(caps.edges, return_counts=True)
    outline = ids >= 0
    np.testing.assert_array_equal(ids[outline], np.unique(edges.edge))
    return bool(np.all(counts[outline] == 1) and np.all(counts[~outline] == 2))


def test_a_square_is_one_face_with_its_own_edges():
    xy = square(0, 1)
    edges = on_plane_edges([[0, 1, 2, 3]])
    caps = build_caps(edges, lambda v: xy[v])
    assert caps.count == 1 and caps.loops == 1 and caps.open_chains == 0
    assert signed_cap_area(caps, xy) == 1.0
    assert every_edge_used_once(caps, edges) and len(caps.new_edges) == 0
    np.testing.assert_array_equal(caps.boundary_edges, [0, 1, 2, 3])


def test_seen_from_behind_gives_the_same_face_turned():
    xy = square(0, 1)
    front = build_caps(on_plane_edges([[0, 1, 2, 3]]), lambda v: xy[v])
    # the other half's side runs the outline the other way
    back = build_caps(on_plane_edges([[0, 3, 2, 1]]), lambda v: xy[v], seen_from_behind=True)
    assert signed_cap_area(back, xy) == -1.0
    assert back.vertices.tolist() == [front.vertices[0]] + front.vertices[:0:-1].tolist()


def test_a_hole_is_bridged_into_hole_free_faces():
    xy = np.concatenate([square(0, 3), square(1, 2)])
    edges = on_plane_edges([[0, 1, 2, 3], [4, 7, 6, 5]])
    caps = build_caps(edges, lambda v: xy[v])
    assert caps.loops == 2 and caps.count >= 2
    assert signed_cap_area(caps, xy) == pytest.approx(9 - 1)
    assert every_edge_used_once(caps, edges)
    for polygon in cap_polygons(caps, xy):
        assert signed_area(polygon) > 0


@pytest.mark.parametrize(
    "squares, outlines, expected",
    [
        # nested, same orientation: covered twice inside
        ([(0, 3), (1, 2)], [[0, 1, 2, 3], [4, 5, 6, 7]], 9 + 1),
        # a hole in a hole: winding -1 inside the inner one
        ([(0, 4), (0.5, 3.5), (1.5, 2.5)], [[0, 1, 2, 3], [4, 7, 6, 5], [8, 11, 10, 9]], 16 - 9 - 1),
    ],
)
def test_nested_loops_cover_each_region_by_its_winding_number(squares, outlines, expected):
    xy = np.concatenate([square(lo, hi) for lo, hi in squares])
    edges = on_plane_edges(outlines)
    caps = build_caps(edges, lambda v: xy[v])
    assert signed_cap_area(caps, xy) == pytest.approx(expected)
    assert every_edge_used_once(caps, edges)


def test_coincident_outlines_give_one_face_each():
    xy = np.concatenate([square(0, 1), square(0, 1)])
    edges = on_plane_edges([[0, 1, 2, 3], [4, 5, 6, 7]], nodes_of=[0, 1, 2, 3, 0, 1, 2, 3])
    caps = build_caps(edges, lambda v: xy[v])
    assert caps.count == 2 and signed_cap_area(caps, xy) == 2.0
    assert every_edge_used_once(caps, edges) and len(caps.new_edges) == 0


def test_an_outline_split_at_seams_is_chained_by_node_with_new_edges_where_vertices_differ():
    # The square's side is split at two corners: vertices 4 and 5 sit where 1 and 3 are.
    xy = np.concatenate([square(0, 1), square(0, 1)[[1, 3]]])
    nodes = [0, 1, 2, 3, 1, 3]
    edges = OnPlaneEdges(
        start=np.array([1, 2, 5, 0]),
        end=np.array([0, 4, 2, 3]),
        edge=np.arange(4),
        end_corner=np.arange(4),
        end_crossing=np.zeros(4, bool),
        start_node=np.array(nodes)[[1, 2, 5, 0]],
        end_node=np.array(nodes)[[0, 4, 2, 3]],
    )
    caps = build_caps(edges, lambda v: xy[v])
    assert caps.count == 1 and caps.open_chains == 0
    assert signed_cap_area(caps, xy) == 1.0
    # two corners continue the side's own edge, two need edges of their own beside it
    assert np.count_nonzero(caps.edges >= 0) == 2 and len(caps.new_edges) == 2
    np.testing.assert_array_equal(caps.boundary_new_edges, [0, 1])


def test_open_outlines_are_counted_and_left_uncapped():
    xy = np.array([[0, 0], [1, 0], [2, 0], [0, 5], [1, 5]], float)
    edges = OnPlaneEdges(
        start=np.array([1, 2, 4]),
        end=np.array([0, 1, 3]),
        edge=np.arange(3),
        end_corner=np.arange(3),
        end_crossing=np.zeros(3, bool),
        start_node=np.array([1, 2, 4]),
        end_node=np.array([0, 1, 3]),
    )
    caps = build_caps(edges, lambda v: xy[v])
    assert caps.count == 0 and caps.open_chains == 2


def diamond(cx, cy, r):
    """Clockwise (a hole's way round): left, top, right, bottom."""
    return np.array([[cx - r, cy], [cx, cy + r], [cx + r, cy], [cx, cy - r]], float)


@pytest.mark.parametrize("offset", [0.0, 0.25])
def test_holes_touching_at_a_vertex_are_bridged_from_the_right_corner(offset):
    # Two diamond holes in a square share the node at (3, 3); a third hole to their right is bridged past them.
    xy = np.concatenate([square(0, 6), diamond(2, 3, 1), diamond(4, 3, 1), diamond(5.5, 3 + offset, 0.3)])
    # the first hole's right corner is the second hole's left one, vertex 8 (vertex 6 is unused)
    outlines = [[0, 1, 2, 3], [4, 5, 8, 7], [8, 9, 10, 11], [12, 13, 14, 15]]
    edges = on_plane_edges(outlines)
    caps = build_caps(edges, lambda v: xy[v])
    assert caps.loops == 4 and caps.open_chains == 0
    assert signed_cap_area(caps, xy) == pytest.approx(36 - 2 - 2 - 0.18)
    assert every_edge_used_once(caps, edges)
    for polygon in cap_polygons(caps, xy):
        assert signed_area(polygon) > 0


def test_locally_inside_knows_convex_and_reflex_corners():
    from blade_slice.core.slice.cap import _locally_inside

    # An L: corner 3 at (1, 1) is reflex.
    l_shape = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    preceding, following = np.roll(np.arange(6), 1), np.roll(np.arange(6), -1)
    inside_point = _locally_inside(l_shape, preceding, following, np.array([0.5, 0.5]), np.arange(6))
    np.testing.assert_array_equal(inside_point, [True, True, True, True, True, True])
    outside_point = _locally_inside(l_shape, preceding, following, np.array([1.5, 1.5]), np.arange(6))
    # (1.5, 1.5) is in the L's notch: the ways there from the notch's corners leave outside,
    # the way from the far corner (0, 0) starts inside
    np.testing.assert_array_equal(outside_point[[2, 3, 4]], [False, False, False])
    assert outside_point[0]
