import dataclasses

import numpy as np
import pytest
from mesh_checks import face_area, signed_volume, unwelded

from blade_slice.core.mesh.mass import (
    MassProperties,
    extent,
    is_closed,
    mass_properties,
    surface_area,
    times_power_of_two,
    volume_and_center,
    volumes_and_centers,
)
from blade_slice.core.mesh.mesh_data import MeshData
from blade_slice.core.mesh.parts import split_parts
from blade_slice.core.slice.slicer import slice_mesh
from tests.support.meshes import shell_in_shell
from tests.support.primitives import (
    c_prism,
    cube,
    flip_faces,
    join_meshes,
    open_grid,
    prism,
    torus,
    uv_sphere,
)
from tests.support.reference_models import reference_model


def box(dims):
    """An axis-aligned box centred at the origin."""
    dx, dy, dz = 0.5 * np.asarray(dims, dtype=np.float64)
    return prism(np.array([[-dx, -dy], [dx, -dy], [dx, dy], [-dx, dy]]), 2 * dz)


def box_second_moment(center, dims, density=1.0):
    """Mass and inertia tensor about the origin of a solid box."""
    center, dims = np.asarray(center, float), np.asarray(dims, float)
    mass = density * np.prod(dims)
    sq = dims**2
    central = mass / 12 * np.diag([sq[1] + sq[2], sq[0] + sq[2], sq[0] + sq[1]])
    return mass, central + mass * (center @ center * np.eye(3) - np.outer(center, center))


def moved(mesh, rotation, translation):
    return MeshData(mesh.positions @ rotation.T + translation, mesh.corner_verts, mesh.face_offsets)


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_cube_volume_center_and_inertia():
    props = mass_properties(cube(2.0), density=3.0)
    assert isinstance(props, MassProperties)
    np.testing.assert_allclose(props.volume, 8.0)
    np.testing.assert_allclose(props.mass, 24.0)
    np.testing.assert_allclose(props.center_of_mass, 0, atol=1e-12)
    np.testing.assert_allclose(props.inertia, 24.0 * 4 / 6 * np.eye(3), atol=1e-12)
    np.testing.assert_allclose(props.area, 24.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        props.volume = 1.0


def test_box_inertia_follows_rotation_and_translation():
    rng = np.random.default_rng(7)
    dims = np.array([1.0, 2.0, 3.5])
    mass, expected = box_second_moment(np.zeros(3), dims, density=2.0)
    rotation = random_rotation(rng)
    translation = np.array([1.0e4, -2.5e3, 7.0e3])
    props = mass_properties(moved(box(dims), rotation, translation), density=2.0)
    np.testing.assert_allclose(props.volume, np.prod(dims), rtol=1e-9)
    np.testing.assert_allclose(props.mass, mass, rtol=1e-9)
    np.testing.assert_allclose(props.center_of_mass, translation, rtol=0, atol=1e-8)
    rotated = rotation @ expected @ rotation.T
    assert np.abs(rotated - np.diag(np.diag(rotated))).max() > 0.1  # off-diagonal terms matter here
    np.testing.assert_allclose(props.inertia, rotated, rtol=0, atol=1e-8)
    np.testing.assert_allclose(props.area, 2 * (2.0 + 3.5 + 7.0), rtol=1e-9)


def test_fine_sphere_matches_analytic_solid_sphere():
    radius = 1.5
    exact_volume = 4 / 3 * np.pi * radius**3
    errors = []
    for segments, rings in [(64, 32), (256, 128)]:
        props = mass_properties(uv_sphere(segments, rings, radius))
        errors.append(abs(props.volume / exact_volume - 1))
        np.testing.assert_allclose(props.center_of_mass, 0, atol=1e-12)
        np.testing.assert_allclose(props.area, 4 * np.pi * radius**2, rtol=4 / rings**2)
        # The polyhedron's own mass, so only the shape of the distribution is compared.
        solid_sphere = 0.4 * props.mass * radius**2 * np.eye(3)
        np.testing.assert_allclose(props.inertia, solid_sphere, rtol=4 / rings**2, atol=1e-12)
    assert errors[1] < 1e-3
    assert errors[1] < errors[0] / 10  # second-order convergence


def test_fine_torus_matches_analytic_solid_torus():
    big, small = 2.0, 0.5
    props = mass_properties(torus(256, 64, big, small))
    np.testing.assert_allclose(props.volume, 2 * np.pi**2 * big * small**2, rtol=2e-3)
    m = props.mass
    expected = np.diag([m * (big**2 / 2 + 5 / 8 * small**2)] * 2 + [m * (big**2 + 3 / 4 * small**2)])
    np.testing.assert_allclose(props.inertia, expected, rtol=2e-3, atol=1e-9)
    np.testing.assert_allclose(props.center_of_mass, 0, atol=1e-12)


def test_sphere_moves_with_its_mesh():
    rng = np.random.default_rng(3)
    sphere = uv_sphere(24, 12)
    base = mass_properties(sphere)
    rotation = random_rotation(rng)
    translation = np.array([-3.0, 40.0, 0.5])
    props = mass_properties(moved(sphere, rotation, translation))
    np.testing.assert_allclose(props.volume, base.volume, rtol=1e-12)
    np.testing.assert_allclose(props.center_of_mass, rotation @ base.center_of_mass + translation, atol=1e-10)
    np.testing.assert_allclose(props.inertia, rotation @ base.inertia @ rotation.T, atol=1e-10)


def test_concave_c_prism_matches_box_minus_notch():
    width, height, depth, thickness, gap = 3.0, 2.0, 0.5, 0.75, 1.25
    mesh = c_prism(width, height, depth, thickness, gap)
    # The fan of a cap from its first corner must contain a backwards triangle, or
    # this test would not exercise concave faces.
    cap = mesh.positions[mesh.faces()[0]]
    fan_turns = np.cross(cap[1:-1] - cap[0], cap[2:] - cap[0])[:, 2]
    assert fan_turns.min() < 0 < fan_turns.max()

    notch_dims = np.array([width - thickness, gap, depth])
    notch_center = np.array([thickness / 2, 0.0, 0.0])
    outer_mass, outer_inertia = box_second_moment(np.zeros(3), [width, height, depth])
    notch_mass, notch_inertia = box_second_moment(notch_center, notch_dims)
    mass = outer_mass - notch_mass
    center = -notch_mass * notch_center / mass
    inertia_origin = outer_inertia - notch_inertia
    expected = inertia_origin - mass * (center @ center * np.eye(3) - np.outer(center, center))

    props = mass_properties(mesh)
    np.testing.assert_allclose(props.volume, mass, rtol=1e-12)
    np.testing.assert_allclose(props.center_of_mass, center, atol=1e-12)
    np.testing.assert_allclose(props.inertia, expected, atol=1e-12)
    section = width * height - notch_dims[0] * gap
    perimeter = 2 * (width + height) + 2 * notch_dims[0]
    np.testing.assert_allclose(props.area, 2 * section + perimeter * depth)
    np.testing.assert_allclose(surface_area(mesh), props.area)


@pytest.mark.parametrize("shape", ["BOX", "SPHERE"])
def test_shell_in_shell_is_the_difference(shape):
    mesh = shell_in_shell(3.0, 1.0, shape, 32, 16)
    if shape == "BOX":
        outer, inner = mass_properties(cube(3.0)), mass_properties(cube(1.0))
    else:
        outer, inner = mass_properties(uv_sphere(32, 16, 1.5)), mass_properties(uv_sphere(32, 16, 0.5))
    props = mass_properties(mesh)
    np.testing.assert_allclose(props.volume, outer.volume - inner.volume, rtol=1e-12)
    np.testing.assert_allclose(props.inertia, outer.inertia - inner.inertia, atol=1e-12)
    np.testing.assert_allclose(props.area, outer.area + inner.area, rtol=1e-12)
    np.testing.assert_allclose(props.center_of_mass, 0, atol=1e-12)
    if shape == "BOX":
        np.testing.assert_allclose(props.volume, 26.0)


def test_agrees_with_an_independent_volume():
    for mesh in [torus(), uv_sphere(9, 5), c_prism(), shell_in_shell(shape="SPHERE")]:
        np.testing.assert_allclose(mass_properties(mesh).volume, signed_volume(mesh), rtol=1e-12)


def test_inward_mesh_has_negative_volume():
    props = mass_properties(flip_faces(cube(2.0)))
    np.testing.assert_allclose(props.volume, -8.0)
    np.testing.assert_allclose(props.center_of_mass, 0, atol=1e-12)


def test_open_meshes_give_the_documented_signed_result():
    flat = mass_properties(open_grid(4, 3, 2.0))
    assert flat.volume == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(flat.inertia, 0)
    np.testing.assert_allclose(flat.area, 4.0)
    np.testing.assert_allclose(flat.center_of_mass, 0, atol=1e-12)
    # A cube without one face: cones from the box centre to the five others.
    closed = cube(2.0)
    lidless = MeshData.from_pydata(closed.positions, closed.faces()[1:])
    np.testing.assert_allclose(mass_properties(lidless).volume, 8.0 * 5 / 6)


def test_empty_mesh_gives_zeros():
    props = mass_properties(MeshData.empty())
    assert props.volume == 0 and props.mass == 0 and props.area == 0
    assert props.center_of_mass.shape == (3,) and not props.center_of_mass.any()
    assert props.inertia.shape == (3, 3) and not props.inertia.any()
    assert surface_area(MeshData.empty()) == 0


def test_float32_positions_are_computed_in_float64():
    mesh = uv_sphere(16, 8)
    single = MeshData(mesh.positions.astype(np.float32), mesh.corner_verts, mesh.face_offsets)
    props = mass_properties(single)
    assert props.inertia.dtype == np.float64
    np.testing.assert_allclose(props.volume, mass_properties(mesh).volume, rtol=1e-6)


def test_surface_area_with_face_mask():
    mesh = uv_sphere(12, 6)
    mask = np.zeros(mesh.num_faces, bool)
    mask[::3] = True
    np.testing.assert_allclose(surface_area(mesh, mask), face_area(mesh)[mask].sum())
    np.testing.assert_allclose(surface_area(mesh), face_area(mesh).sum())
    with pytest.raises(ValueError, match="face_mask"):
        surface_area(mesh, mask[:-1])


def test_bad_density_raises():
    with pytest.raises(ValueError, match="density"):
        mass_properties(cube(), density=float("nan"))


# -- far from unit size, and bad input ---------------------------------------------------------


def scaled(mesh, factor, dtype=np.float64):
    return MeshData((mesh.positions * factor).astype(dtype), mesh.corner_verts, mesh.face_offsets)


@pytest.mark.parametrize("exponent", [-200, -70, -25, 25, 70, 200])
def test_mass_properties_scale_exactly_with_the_mesh(exponent):
    mesh = moved(torus(12, 6), random_rotation(np.random.default_rng(1)), np.array([0.3, -1.2, 2.0]))
    base, props = mass_properties(mesh), mass_properties(scaled(mesh, 2.0**exponent))
    np.testing.assert_allclose(props.volume, np.ldexp(base.volume, 3 * exponent), rtol=1e-13)
    np.testing.assert_allclose(props.area, np.ldexp(base.area, 2 * exponent), rtol=1e-13)
    np.testing.assert_allclose(props.center_of_mass, np.ldexp(base.center_of_mass, exponent), rtol=1e-13)
    np.testing.assert_allclose(
        props.inertia,
        np.ldexp(base.inertia, 5 * exponent),
        rtol=1e-12,
        atol=np.ldexp(1e-12 * np.abs(base.inertia).max(), 5 * exponent),
    )
    volume, center = volume_and_center(scaled(mesh, 2.0**exponent))
    np.testing.assert_allclose(volume, props.volume, rtol=1e-13)
    np.testing.assert_allclose(center, props.center_of_mass, rtol=1e-13)


@pytest.mark.parametrize(
    "size, dtype", [(1e-37, np.float64), (1e-37, np.float32), (3e38, np.float32), (1e60, np.float64)]
)
def test_tiny_and_huge_cubes_have_their_exact_mass_properties(size, dtype):
    mesh = scaled(cube(1.0), size, dtype)
    side = float(np.ptp(mesh.positions.astype(np.float64)[:, 0]))
    props = mass_properties(mesh, density=2.0)
    np.testing.assert_allclose(props.volume, side**3, rtol=1e-6)
    np.testing.assert_allclose(props.mass, 2 * side**3, rtol=1e-6)
    np.testing.assert_allclose(props.area, 6 * side**2, rtol=1e-6)
    np.testing.assert_allclose(props.center_of_mass, 0, atol=1e-12 * side)
    inertia = 2 * side**3 * side**2 / 6  # a solid cube about its centre: m a^2 / 6
    np.testing.assert_allclose(props.inertia, inertia * np.eye(3), rtol=1e-6, atol=1e-12 * inertia)
    # volume_and_center multiplies in the positions' precision: float32 products round at 1e-7
    np.testing.assert_allclose(volume_and_center(mesh)[0], props.volume, rtol=1e-12 if dtype == np.float64 else 1e-6)


@pytest.mark.parametrize("size, what", [(1e200, "area"), (1e100, "inertia")])
def test_mass_properties_beyond_float64_are_refused_not_an_overflow(size, what):
    with pytest.raises(ValueError, match=f"the {what} of this mesh overflows float64"):
        mass_properties(scaled(cube(1.0), size))


def test_volume_and_center_of_a_huge_cube_up_to_what_float64_holds():
    volume, center = volume_and_center(scaled(cube(1.0), 1e100))
    np.testing.assert_allclose(volume, 1e300, rtol=1e-12)
    np.testing.assert_allclose(center, 0, atol=1e88)
    with pytest.raises(ValueError, match="the volume of this mesh overflows float64"):
        volume_and_center(scaled(cube(1.0), 1e200))


@pytest.mark.parametrize("value", [np.nan, np.inf])
@pytest.mark.parametrize("measure", [mass_properties, surface_area, volume_and_center])
def test_non_finite_positions_are_refused(measure, value):
    mesh = cube()
    mesh.positions[5, 2] = value
    with pytest.raises(ValueError, match="vertex 5 has a NaN or infinite position"):
        measure(mesh)


def without_last_face(mesh: MeshData) -> MeshData:
    return MeshData(mesh.positions, mesh.corner_verts[: mesh.face_offsets[-2]], mesh.face_offsets[:-1])


def test_closed_meshes_are_closed_also_when_split_at_seams():
    for mesh in (cube(), uv_sphere(16, 8), torus()):
        assert is_closed(mesh)
        assert is_closed(unwelded(mesh, "FACE"))
    assert is_closed(unwelded(uv_sphere(16, 8), "UVMap"))


def test_open_meshes_are_not_closed():
    assert not is_closed(open_grid())
    assert not is_closed(without_last_face(cube()))
    assert not is_closed(unwelded(without_last_face(uv_sphere(16, 8)), "FACE"))
    assert not is_closed(MeshData.empty())


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_extent_is_the_bounding_box_size_along_each_axis_in_the_positions_type(dtype):
    positions = np.random.default_rng(7).normal(size=(1000, 3)).astype(dtype) * np.array([1.0, 20.0, 0.001], dtype)
    size = extent(positions)
    assert size.dtype == dtype
    assert np.array_equal(size, positions.max(axis=0) - positions.min(axis=0))
    assert np.array_equal(extent(np.zeros((0, 3), dtype)), np.zeros(3))


def _float32(mesh: MeshData) -> MeshData:
    return MeshData(
        mesh.positions.astype(np.float32), mesh.corner_verts, mesh.face_offsets, mesh.edges, mesh.corner_edges
    )


def _halves_and_parts(mesh: MeshData) -> list[MeshData]:
    """Both halves of three cuts of `mesh`, and each half's parts: closed or open, capped or not."""
    found = []
    for normal in ([0.31, -0.22, 0.92], [1.0, 0.1, 0.0], [0.2, 1.0, -0.4]):
        result = slice_mesh(mesh, [0.013, -0.021, 0.037], normal)
        for half in (result.upper, result.lower):
            found.append(half)
            found += [part.mesh for part in split_parts(half)][1:]
    return found


@pytest.mark.parametrize(
    "shape",
    ["sphere", "torus", "joined spheres", "edge-split cube", "open sphere", "cow"],
)
def test_float32_halves_have_the_float64_volume_and_centre_up_to_float32_rounding(shape):
    """Blender's float32 halves are summed from float32 products: they match the float64 tetrahedra (as
    `mass_properties` sums them, about the same point) to float32 rounding, closed or open, whole or in parts."""
    mesh = {
        "sphere": lambda: uv_sphere(48, 24, triangulate=True),
        "torus": lambda: torus(32, 16),
        "joined spheres": lambda: join_meshes(*(_float32(uv_sphere(24, 12, radius=r)) for r in (1.0, 0.5))),
        "edge-split cube": lambda: unwelded(cube(), "FACE"),
        "open sphere": lambda: without_last_face(uv_sphere(24, 12, triangulate=True)),
        "cow": lambda: reference_model("cow"),
    }[shape]()
    for half in _halves_and_parts(_float32(mesh)):
        volume, center = volume_and_center(half)
        exact = mass_properties(half)
        size = float(extent(half.positions).max())
        assert volume == pytest.approx(exact.volume, rel=1e-6, abs=1e-6 * size**3)
        if abs(exact.volume) > 1e-3 * size**3:
            np.testing.assert_allclose(center, exact.center_of_mass, atol=1e-6 * size)


def test_float32_cones_that_cancel_out_are_summed_again_in_float64():
    """Two sheets of one size facing up, one above the box's centre and one below, gridded differently: their
    cones cancel to float32 noise, which would make a centre of it; summed again in float64 they have no
    volume and the box's centre."""
    sheets = [moved(open_grid(n, n), np.eye(3), np.array([0.25, 0.5, z])) for n, z in ((8, 1.0), (7, -1.0))]
    volume, center = volume_and_center(_float32(join_meshes(*sheets)))
    assert abs(volume) < 1e-12
    np.testing.assert_allclose(center, [0.25, 0.5, 0.0], atol=1e-7)


def test_volumes_and_centers_of_several_meshes_are_each_mesh_alone():
    """A cut's pieces measured in one pass: each gets what it gets alone (to float rounding: the sums run per
    mesh), whatever sits beside it: closed or open (summed again in float64), empty, far from unit size, of
    the other dtype, or large enough to be measured alone."""
    sphere = _float32(uv_sphere(48, 24, triangulate=True))
    halves = _halves_and_parts(sphere)[:4]
    sheets = [moved(open_grid(n, n), np.eye(3), np.array([0.25, 0.5, z])) for n, z in ((8, 1.0), (7, -1.0))]
    meshes = [
        *halves,
        MeshData.empty(like=sphere),
        _float32(join_meshes(*sheets)),
        _float32(without_last_face(uv_sphere(24, 12))),
        _float32(moved(torus(32, 16), np.eye(3) * 1e4, np.array([3e4, 0.0, -1e4]))),
        uv_sphere(24, 12),
        _float32(uv_sphere(128, 90, triangulate=True)),  # above the joined size
    ]
    together = volumes_and_centers(meshes)
    assert len(together) == len(meshes)
    for mesh, (volume, center) in zip(meshes, together):
        alone_volume, alone_center = volume_and_center(mesh)
        size = float(extent(mesh.positions).max()) if mesh.num_vertices else 1.0
        assert volume == pytest.approx(alone_volume, rel=1e-12, abs=1e-12 * size**3)
        np.testing.assert_allclose(center, alone_center, rtol=0, atol=1e-12 * size)
    empty_volume, empty_center = together[len(halves)]
    assert empty_volume == 0.0 and np.array_equal(empty_center, np.zeros(3))
    assert volumes_and_centers([]) == []


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_scaling_by_a_power_of_two_is_ldexp_bit_for_bit(dtype):
    """Meshes are measured at unit size by multiplying by a power of two: the same values as `np.ldexp`, signed
    zeros, subnormals and overflows included, and `np.ldexp` itself beyond the powers the dtype holds."""
    rng = np.random.default_rng(3)
    limits = np.finfo(dtype)
    values = (rng.normal(size=2000) * np.exp(rng.uniform(-60, 60, 2000))).astype(dtype)
    values[:6] = [0.0, -0.0, limits.smallest_subnormal, -limits.tiny, limits.max, 1.0]
    for power in (-1100, -200, -150, -127, -126, -40, -1, 0, 1, 7, 127, 128, 1023, 1100):
        with np.errstate(over="ignore", under="ignore"):
            expected = np.ldexp(values, power)
            scaled = values.copy()
            times_power_of_two(scaled, power)
        assert scaled.dtype == dtype
        np.testing.assert_array_equal(scaled, expected)
        np.testing.assert_array_equal(np.signbit(scaled), np.signbit(expected))
