"""Membrane geometry: closest point on a triangle, meshes, pressure resultants, enclosed volume."""

import math

import numpy as np
import pytest

from granulab.engine.kernels.membrane_geometry import closest_on_triangle
from granulab.engine.kernels.membrane_loads import pressure_resultant
from granulab.engine.membrane import assemble, planar_sheet, sleeve, strip_mesh


def brute_closest(p, a, b, c):
    """Closest point by candidates: the projection on the plane if it falls inside, and the
    closest point of each edge segment (clamped projection); the nearest wins."""
    best = []
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n)
    q = p - np.dot(p - a, n) * n
    m = np.array([b - a, c - a]).T
    uv, *_ = np.linalg.lstsq(m, q - a, rcond=None)
    if uv[0] >= 0 and uv[1] >= 0 and uv.sum() <= 1:
        best.append(q)
    for s, e in ((a, b), (b, c), (c, a)):
        t = np.clip(np.dot(p - s, e - s) / np.dot(e - s, e - s), 0, 1)
        best.append(s + t * (e - s))
    best = np.array(best)
    return best[np.argmin(np.linalg.norm(best - p, axis=1))]


def test_closest_point_matches_brute_force_for_random_placements():
    rng = np.random.default_rng(7)
    regions = set()
    for _ in range(3000):
        a, b, c = rng.normal(size=(3, 3))
        p = rng.normal(scale=2.0, size=3)
        qx, qy, qz, wa, wb, wc, region = closest_on_triangle(*p, *a, *b, *c)
        q = np.array([qx, qy, qz])
        ref = brute_closest(p, a, b, c)
        assert np.linalg.norm(q - ref) < 1e-9
        assert abs(wa + wb + wc - 1) < 1e-12 and min(wa, wb, wc) >= -1e-12
        assert np.linalg.norm(wa * a + wb * b + wc * c - q) < 1e-9
        regions.add(region)
        # the region says which weights vanish
        zero = {0: (), 1: (1, 2), 2: (0, 2), 3: (0, 1), 4: (2,), 5: (0,), 6: (1,)}[region]
        assert all(abs((wa, wb, wc)[k]) < 1e-12 for k in zero)
    assert regions == set(range(7))


def test_strip_mesh_rows_are_offset_and_triangles_nearly_equilateral():
    uv, tri, corner = strip_mesh([0.0, 0.1], [0.0, 0.2], 0.01, closed=False)
    rows = np.unique(uv[:, 1])
    assert np.allclose(np.diff(rows), np.diff(rows)[0])
    even = np.sort(uv[uv[:, 1] == rows[0], 0])
    odd = np.sort(uv[uv[:, 1] == rows[1], 0])
    assert np.allclose(odd[1:-1], even[:-1] + 0.005)  # offset by half an edge (and the ends kept)
    p = np.column_stack([uv, np.zeros(len(uv))])[tri]
    area = 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2]
    assert np.all(area > 0)  # counter-clockwise
    assert area.sum() == pytest.approx(0.1 * 0.2, rel=1e-12)  # the strip is covered once
    interior = (p[:, :, 0].min(axis=1) > 0.011) & (p[:, :, 0].max(axis=1) < 0.089)
    edges = np.linalg.norm(p[interior][:, [1, 2, 0]] - p[interior], axis=2)
    assert edges.max() / edges.min() < 1.02


def test_sleeve_is_closed_outward_and_has_corner_columns():
    lo, hi = np.array([-0.05, -0.03]), np.array([0.05, 0.03])
    s = sleeve(lo, hi, (-0.1, 0.1), 0.007)
    m = assemble([s], 1e-4)
    # every edge belongs to two triangles except those on the top and bottom rims: a closed tube
    e = np.sort(np.concatenate([m.tri[:, [0, 1]], m.tri[:, [1, 2]], m.tri[:, [2, 0]]]), axis=1)
    _, count = np.unique(e, axis=0, return_counts=True)
    rim = np.count_nonzero(count == 1)
    assert set(count) <= {1, 2}
    z = m.node_pos[:, 2]
    assert rim == np.count_nonzero(z == z.min()) + np.count_nonzero(z == z.max())  # a closed loop per rim
    # every triangle lies on one face (none cuts a corner) and points out
    p = m.node_pos[m.tri]
    a = m.area_vectors()
    on_x = np.all(np.abs(np.abs(p[:, :, 0]) - 0.05) < 1e-12, axis=1)
    on_y = np.all(np.abs(np.abs(p[:, :, 1]) - 0.03) < 1e-12, axis=1)
    assert np.all(on_x | on_y)
    centre = p.mean(axis=1)
    assert np.all(a[:, 0] * centre[:, 0] + a[:, 1] * centre[:, 1] > 0)
    assert np.all(np.abs(a[:, 2]) < 1e-15)
    assert np.sum(np.linalg.norm(a, axis=1)) == pytest.approx(2 * (0.1 + 0.06) * 0.2, rel=1e-12)


def _region(ylo, yhi, zlo, zhi):
    return np.array([ylo, zlo]), np.array([yhi, zhi])


@pytest.mark.parametrize("follower", [False, True])
def test_pressure_on_a_flat_sheet_is_sigma_times_the_active_area(follower):
    m = assemble([planar_sheet("x+", 0.05, (-0.031, 0.034), (-0.11, 0.125), 0.0064)], 1e-4)
    lo, hi = _region(-0.02, 0.0237, -0.0913, 0.1)  # region edges cut through triangles
    out = np.zeros(3)
    pressure_resultant(m.node_pos, m.tri, m.tri_dir, 2e5, follower, lo, hi, True, out)
    area = (0.0237 + 0.02) * (0.1 + 0.0913)
    assert out[0] == pytest.approx(-2e5 * area, rel=1e-12)
    assert abs(out[1]) + abs(out[2]) < 1e-9 * 2e5 * area


def test_fixed_pressure_uses_the_projected_area_and_the_face_normal():
    m = assemble([planar_sheet("x+", 0.05, (-0.05, 0.05), (-0.1, 0.1), 0.01)], 1e-4)
    angle = math.radians(20)  # tilt the sheet about z: projected area on the y–z plane = cos(20°)·A
    rot = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0], [0, 0, 1]])
    tilted = (m.node_pos - [0.05, 0, 0]) @ rot.T
    lo, hi = _region(-np.inf, np.inf, -0.08, 0.08)
    fixed, follower = np.zeros(3), np.zeros(3)
    pressure_resultant(tilted, m.tri, m.tri_dir, 1e5, False, lo, hi, False, fixed)
    pressure_resultant(tilted, m.tri, m.tri_dir, 1e5, True, lo, hi, False, follower)
    area = 0.1 * 0.16
    assert fixed == pytest.approx([-1e5 * area * math.cos(angle), 0, 0], abs=1e-9)
    assert follower == pytest.approx([-1e5 * area * math.cos(angle), -1e5 * area * math.sin(angle), 0], abs=1e-9)


def test_follower_load_of_a_closed_deformed_sleeve_has_no_resultant():
    lo, hi = np.array([-0.05, -0.05]), np.array([0.05, 0.05])
    m = assemble([sleeve(lo, hi, (-0.12, 0.12), 0.0064)], 1e-4)
    rng = np.random.default_rng(3)
    z = m.node_pos[:, 2]
    # bulge and wrinkle the middle; the cross-sections at the clipping planes stay as they were,
    # so that the clipped tube with the two platens is a closed surface
    shape = np.clip((0.08 - np.abs(z)) / 0.02, 0, 1)[:, None]
    m.node_pos += shape * (rng.normal(scale=5e-4, size=m.node_pos.shape) + 0.01 * m.node_normal)
    assert np.all(np.einsum("ij,ij->i", m.area_vectors(), m.tri_dir) > 0)  # no triangle inside out
    rlo, rhi = _region(-np.inf, np.inf, -0.1, 0.1)
    out = np.zeros(3)
    pressure_resultant(m.node_pos, m.tri, m.tri_dir, 2e5, True, rlo, rhi, False, out)
    total = 2e5 * 0.4 * 0.2
    assert np.all(np.abs(out) < 1e-12 * total)


def _pressure_on_nodes(m, inward_only, lo, hi):
    """Pressure part of every node's load [N] (springs of zero stiffness, no contacts)."""
    from granulab.engine.kernels.membrane_loads import node_forces, pressure_loads
    from granulab.engine.membrane import MembraneContacts

    pressure_loads(m.node_pos, m.tri, m.tri_dir, m.pressure, m.follower, lo, hi, False, m.tri_force, m.clip_scratch)
    m.stiffness, m.inward_only = 0.0, inward_only
    law, sheet = m.kernel_arrays()
    none = MembraneContacts()
    none._empty(0, m.node_count)
    none._allocate(0)
    node_forces(law, sheet, none.kernel_arrays())
    return m.node_force.copy()


def test_inward_only_pressure_stops_the_fins_of_a_sleeve_without_changing_the_faces():
    """A sleeve whose faces have sunk by 1.5 edges while its corner columns stayed (the grains gave
    way next to the corners): the triangles next to a corner node overhang and their follower loads
    push it out; inward only, nothing pushes it out, and the face nodes keep their loads."""
    lo, hi = np.array([-0.03, -0.03]), np.array([0.03, 0.03])
    edge = 0.006
    m = assemble([sleeve(lo, hi, (-0.06, 0.06), edge)], 1e-4, pressure=2e5, follower=True)
    corner = np.abs(np.abs(m.node_normal[:, 0]) - np.abs(m.node_normal[:, 1])) < 1e-12
    m.node_pos[~corner] -= 1.5 * edge * m.node_normal[~corner]
    rlo, rhi = _region(-np.inf, np.inf, -0.04, 0.04)
    free = _pressure_on_nodes(m, False, rlo, rhi)
    cut = _pressure_on_nodes(m, True, rlo, rhi)
    mid = np.abs(m.node_pos[:, 2]) < 0.03
    outward_free = np.einsum("ij,ij->i", free, m.node_normal)
    outward_cut = np.einsum("ij,ij->i", cut, m.node_normal)
    assert np.all(outward_free[corner & mid] > 0.1)  # the fins' push, > 0.1 N on every corner node
    assert np.all(outward_cut <= 1e-12)  # (round-off of the projection)
    # the cut removes only the outward part: what is left is the load's part across the normal
    tangential = free - outward_free[:, None] * m.node_normal
    assert np.allclose(cut[corner & mid], tangential[corner & mid], atol=1e-15)
    assert np.array_equal(cut[~corner], free[~corner])  # the sunk faces are pushed in as before


def test_cover_plates_hold_the_nodes_outside_the_region_on_a_chamfered_face_plane():
    """A sheet sunk 1 cm into the sample everywhere: inside the region the nodes stay where they
    are; outside it, at a distance u from its border, they come back to a depth of max(0, c − u)."""
    from granulab.engine.kernels.membrane_nodes import move_nodes

    chamfer = 0.003
    m = assemble([planar_sheet("x+", 0.05, (-0.05, -0.04, 0.04, 0.05), (-0.1, -0.08, 0.08, 0.1), 0.004)], 1e-4)
    m.node_pos[:, 0] -= 0.01
    lo, hi = _region(-0.04, 0.04, -0.08, 0.08)
    y, z = m.node_pos[:, 1], m.node_pos[:, 2]
    u = np.maximum.reduce([-0.08 - z, z - 0.08, -0.04 - y, y - 0.04])
    m.node_force[:] = 0.0
    m.damping, m.chamfer = 0.0, chamfer
    law, sheet = m.kernel_arrays()
    move_nodes(1e-9, law, sheet, lo, hi, True, m.node_pos.copy(), np.ones(m.node_count))
    depth = 0.05 - m.node_pos[:, 0]
    assert np.all(depth[u <= 0] == pytest.approx(0.01, abs=1e-12))
    outside = u > 0
    assert np.allclose(depth[outside], np.maximum(0.0, chamfer - u[outside]), atol=1e-12)
    assert np.any(outside & (u < chamfer)) and np.any(u >= chamfer)  # both parts of the plates are tested


def test_enclosed_volume_of_sheets_and_sleeve():
    sheets = [planar_sheet("x-", -0.04, (-0.07, 0.07), (-0.13, 0.13), 0.0064),
              planar_sheet("x+", 0.05, (-0.07, 0.07), (-0.13, 0.13), 0.0064)]
    m = assemble(sheets, 1e-4)
    lo, hi = _region(-0.05, 0.05, -0.1, 0.1)
    assert m.enclosed_volume(lo, hi, True) == pytest.approx(0.09 * 0.1 * 0.2, rel=1e-12)
    # a bulge x → x + b·cos: the volume grows by the integral of the bulge over the region
    y, z = m.node_pos[:, 1], m.node_pos[:, 2]
    b = 0.004 * np.cos(np.pi * y / 0.14) * np.cos(np.pi * z / 0.26)
    m.node_pos[:, 0] += np.where(m.node_pos[:, 0] > 0, b, -b)
    exact = 0.09 * 0.1 * 0.2 + 2 * 0.004 * (0.28 / np.pi * np.sin(np.pi * 0.05 / 0.14)) * (0.52 / np.pi * np.sin(np.pi * 0.1 / 0.26))
    assert m.enclosed_volume(lo, hi, True) == pytest.approx(exact, rel=2e-3)  # mesh error
    s = assemble([sleeve(np.array([-0.05, -0.05]), np.array([0.05, 0.05]), (-0.12, 0.12), 0.0064)], 1e-4)
    lo, hi = _region(-np.inf, np.inf, -0.1, 0.1)
    assert s.enclosed_volume(lo, hi, False) == pytest.approx(0.1 * 0.1 * 0.2, rel=1e-12)


def test_candidate_search_finds_exactly_the_pairs_within_reach():
    """The grid search returns the (sphere, triangle) pairs closer than r + the triangle's reach, as all pairs do."""
    from granulab.engine.kernels.membrane_candidates import candidate_pairs

    rng = np.random.default_rng(5)
    m = assemble([sleeve(np.array([-0.03, -0.02]), np.array([0.03, 0.02]), (-0.06, -0.05, 0.05, 0.06), 0.006)], 1e-4)
    m.node_pos += rng.normal(scale=5e-4, size=m.node_pos.shape)
    pos = rng.uniform([-0.035, -0.025, -0.06], [0.035, 0.025, 0.06], size=(400, 3))
    radius = rng.uniform(0.001, 0.003, size=400)
    reach = rng.uniform(0.0004, 0.0012, m.triangle_count)  # each triangle's own
    first, second = candidate_pairs(pos, radius, reach, m.node_pos, m.tri)
    expected = []
    for i in range(len(pos)):
        for t in range(m.triangle_count):
            q = closest_on_triangle(*pos[i], *m.node_pos[m.tri[t, 0]], *m.node_pos[m.tri[t, 1]], *m.node_pos[m.tri[t, 2]])
            if np.linalg.norm(pos[i] - np.array(q[:3])) <= radius[i] + reach[t]:
                expected.append((i, t))
    assert len(expected) > 100
    assert list(zip(first.tolist(), second.tolist())) == expected


def test_candidate_search_holds_triangles_with_more_spheres_than_its_single_pass_holds():
    from granulab.engine.kernels.membrane_candidates import CAPACITY, candidate_pairs

    rng = np.random.default_rng(6)
    node_pos = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.1, 0.1, 0.0]])
    tri = np.array([[0, 1, 2], [1, 3, 2]])
    pos = np.column_stack([rng.uniform(0.0, 0.05, 300), rng.uniform(0.0, 0.04, 300), rng.uniform(-0.002, 0.002, 300)])
    radius = np.full(300, 0.001)
    first, second = candidate_pairs(pos, radius, np.full(2, 0.0005), node_pos, tri)
    hits = np.abs(pos[:, 2]) <= 0.0015  # all of them lie over the first triangle
    assert np.count_nonzero(hits) > 3 * CAPACITY
    assert list(zip(first.tolist(), second.tolist())) == [(i, 0) for i in np.flatnonzero(hits)]


def _crossings_brute_force(points, direction, node_pos, tri):
    """The ray-crossing count of every point against every triangle (the half-open rule of
    kernels.membrane_geometry.ray_crossings, without its grid)."""
    counts = np.zeros(len(points), dtype=np.int64)
    a, b, e = node_pos[tri[:, 0]], node_pos[tri[:, 1]], node_pos[tri[:, 2]]
    d = (b[:, 1] - a[:, 1]) * (e[:, 2] - a[:, 2]) - (b[:, 2] - a[:, 2]) * (e[:, 1] - a[:, 1])
    for i, (px, py, pz) in enumerate(points):
        with np.errstate(divide="ignore", invalid="ignore"):
            wb = ((py - a[:, 1]) * (e[:, 2] - a[:, 2]) - (pz - a[:, 2]) * (e[:, 1] - a[:, 1])) / d
            we = ((b[:, 1] - a[:, 1]) * (pz - a[:, 2]) - (b[:, 2] - a[:, 2]) * (py - a[:, 1])) / d
        wa = 1.0 - wb - we
        inside = (d != 0) & ~((wa < 0) | (wb < 0) | (we <= 0) | ((wa == 0) & (wb == 0)))
        x = wa * a[:, 0] + wb * b[:, 0] + we * e[:, 0]
        counts[i] = np.count_nonzero(inside & ((x - px) * direction > 0))
    return counts


def test_ray_crossings_of_a_crumpled_sleeve_equal_brute_force_and_tell_inside_from_outside():
    from granulab.engine.kernels.membrane_geometry import ray_crossings

    rng = np.random.default_rng(11)
    m = assemble([sleeve(np.array([-0.03, -0.02]), np.array([0.03, 0.02]), (-0.06, -0.05, 0.05, 0.06), 0.006)], 1e-4)
    points = rng.uniform([-0.04, -0.03, -0.05], [0.04, 0.03, 0.05], size=(3000, 3))
    inside = (np.abs(points[:, 0]) < 0.03) & (np.abs(points[:, 1]) < 0.02)
    counts = np.zeros(len(points), dtype=np.int64)
    ray_crossings(points, 1.0, m.node_pos, m.tri, np.ones(m.triangle_count, dtype=bool), counts)
    assert np.array_equal(counts % 2 == 1, inside)  # the flat sleeve: odd exactly inside
    m.node_pos += rng.normal(scale=1.5e-3, size=m.node_pos.shape)  # crumpled: folds, overhangs
    mask = rng.random(m.triangle_count) < 0.9
    for direction in (1.0, -1.0):
        ray_crossings(points, direction, m.node_pos, m.tri, mask, counts)
        assert np.array_equal(counts, _crossings_brute_force(points, direction, m.node_pos, m.tri[mask]))
    assert counts.max() >= 3  # the folds are crossed too
