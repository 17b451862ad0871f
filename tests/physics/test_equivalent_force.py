"""The equivalent-force boundary: each face carries σ × its area, shared by the spheres within δ
of their cell's outermost surface with tapered weights (checked against a brute-force selection),
loads that change continuously with the positions, the column volume (exact on a cubic
lattice), thread-count independence and a checkpointed test that continues bit for bit."""

import numba
import numpy as np
import pytest

from tests.helpers import lattice_packing, load_sim as load, make_sim, run_and_resume
from granulab.config import TestSpec, run_spec
from granulab.engine.bodies import solid_volume
from granulab.lab.boundaries.face_grid import cell_reach, tapered_loads
from granulab.engine.threads import use_threads
from granulab.errors import SpecError
from granulab.lab.compression import attach_recorders, setup_test
from granulab.lab.boundaries import EquivalentForceBoundary

BOX = np.array([0.06, 0.05, 0.1])


def cloud(seed=3, n=1500):
    """A random cloud of spheres (radii 1.5–2.5 mm, overlaps allowed) in the box [0, BOX]."""
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.0015, 0.0025, n)
    pos = rng.uniform(0.0, 1.0, (n, 3)) * (BOX - 2 * radii[:, None]) + radii[:, None]
    return make_sim(pos, radii, box=((0.0, 0.0, 0.0), tuple(BOX)))


def lattice(n, d=0.004):
    """Spheres of diameter d on a cubic lattice of n = (nx, ny, nz) touching each other and the
    walls of the box [0, n·d]."""
    idx = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3)
    return make_sim((idx + 0.5) * d, np.full(len(idx), 0.5 * d), box=((0.0, 0.0, 0.0), tuple(np.array(n) * d)))


def installed(sim, **spec):
    """An equivalent-force boundary installed on ``sim`` without seating."""
    ef = dict(seating_steps=0, **spec.pop("equivalent_force", {}))
    boundary = EquivalentForceBoundary()
    boundary.install(sim, TestSpec(boundary="equivalent_force", equivalent_force=ef, **spec))
    return boundary


def face_position(boundary, axis, side):
    """(the face's outward position side·x [m], its b faces' (±inf: walls)), per row."""
    nz = boundary.nz
    lo, hi = (np.full(nz, x) for x in boundary.faces_mid[axis])
    b_faces = boundary.faces_mid.get(1 - axis, (-np.inf, np.inf))
    return (hi if side > 0 else -lo), tuple(np.full(nz, x) for x in b_faces)


def face_loads(sim, boundary, axis, side):
    """The loads of one face alone (N, 3) [N], and the face's area [m²]."""
    s = sim.spheres
    cell, area = boundary.grid(sim, axis)
    minus, plus = cell_reach(s.pos, s.radius, cell, axis, area.size)
    ext = np.zeros_like(s.pos)
    face, (b_lo, b_hi) = face_position(boundary, axis, side)
    tapered_loads(s.pos, s.radius, cell, axis, side, plus if side > 0 else minus, boundary.depth,
                  boundary.stress[axis] * area, face, b_lo, b_hi, ext)
    return ext, area.sum()


def brute_force_loads(sim, boundary, axis, side):
    """The same face's loads cell by cell: the cells' edges span the b faces, row k carries σ ×
    its width (between the b faces at that height) × its height, an equal share for each
    occupied cell; the spheres whose surface lies
    less than δ below their cell's outermost one share it by weights ρ − (ρ_max − δ), times the
    factor that fades out a sphere lying deeper behind this face than behind a b face."""
    s, w = sim.spheres, sim.walls
    b = 1 - axis
    nz, nb = boundary.nz, boundary.nb[axis]
    if b in boundary.axes:
        edges, (lo, hi) = boundary.faces_mid[b], boundary.faces_at[b]
    else:
        edges = (w.pos[w.index("y-")], w.pos[w.index("y+")])
        lo, hi = np.full(nz, edges[0]), np.full(nz, edges[1])
    z0, z1 = w.pos[w.index("z-")], w.pos[w.index("z+")]
    iz = np.clip(np.floor((s.pos[:, 2] - z0) / (z1 - z0) * nz).astype(int), 0, nz - 1)
    ib = np.clip(np.floor((s.pos[:, b] - edges[0]) / (edges[1] - edges[0]) * nb).astype(int), 0, nb - 1)
    inside = (s.pos[:, 2] >= z0) & (s.pos[:, 2] <= z1)
    reach = side * s.pos[:, axis] + s.radius
    face, (b_lo, b_hi) = face_position(boundary, axis, side)
    behind_b = np.minimum(b_hi[iz] - (s.pos[:, b] + s.radius), (s.pos[:, b] - s.radius) - b_lo[iz])
    own = np.clip(1 + (behind_b - (face[iz] - reach)) / boundary.depth, 0, 1)
    ext = np.zeros_like(s.pos)
    for k in range(nz):  # every row of these clouds and lattices has an occupied cell
        shares = []
        for j in range(nb):
            members = np.flatnonzero(inside & (ib == j) & (iz == k))
            if members.size:
                top = reach[members].max()
                near = members[(reach[members] > top - boundary.depth) & (own[members] > 0)]
                weights = (reach[near] - (top - boundary.depth)) * own[near]
                if near.size:
                    shares.append((near, weights / weights.sum()))
        row_load = boundary.stress[axis] * (hi[k] - lo[k]) * (z1 - z0) / nz
        for near, share in shares:
            ext[near, axis] -= side * row_load / len(shares) * share
    return ext


FACES = [(0, -1.0), (0, 1.0), (1, -1.0), (1, 1.0)]


@pytest.mark.parametrize("kind", ["triaxial", "true_triaxial", "plane_strain"])
def test_each_face_carries_its_stress_times_its_area_along_its_inward_normal(kind):
    sim = cloud()
    extra = dict(stress_y=120e3) if kind == "true_triaxial" else {}
    boundary = installed(sim, type=kind, confining_stress=200e3, **extra)
    faces = boundary.faces_at, boundary.faces_mid
    boundary.apply(sim)
    boundary.faces_at, boundary.faces_mid = faces  # the grids of the update just made
    total = np.zeros_like(sim.spheres.pos)
    faces = FACES[:2] if kind == "plane_strain" else FACES
    for axis, side in faces:
        ext, area = face_loads(sim, boundary, axis, side)
        stress = 120e3 if (kind == "true_triaxial" and axis == 1) else 200e3
        assert ext[:, axis].sum() == pytest.approx(-side * stress * area, rel=1e-12)
        assert np.all(-side * ext[:, axis] >= 0) and np.all(ext[:, [a for a in range(3) if a != axis]] == 0)
        total += ext
    assert np.allclose(sim.spheres.external, total, rtol=0, atol=1e-12 * np.abs(total).max())
    w = sim.walls
    h = w.pos[w.index("z+")] - w.pos[w.index("z-")]
    if kind == "plane_strain":  # the face spans the rigid y walls; no load along y
        assert face_loads(sim, boundary, 0, 1.0)[1] == pytest.approx(BOX[1] * h, rel=1e-12)
        assert np.all(sim.spheres.external[:, 1] == 0)
    else:  # the x faces' rows span the y faces, row by row
        lo, hi = boundary.faces_at[1]
        assert face_loads(sim, boundary, 0, 1.0)[1] == pytest.approx(np.sum(hi - lo) * h / boundary.nz, rel=1e-12)


@pytest.mark.parametrize("kind, depth", [("triaxial", 0.5), ("triaxial", 1.5), ("plane_strain", 0.3)])
def test_only_spheres_within_depth_of_their_cells_outermost_surface_share_its_load(kind, depth):
    sim = cloud(seed=7)
    boundary = installed(sim, type=kind, equivalent_force=dict(depth_diameters=depth))
    boundary.apply(sim)  # the faces now at the median surfaces, not on the walls
    for axis, side in FACES[:2] if kind == "plane_strain" else FACES:
        ext, _ = face_loads(sim, boundary, axis, side)
        reference = brute_force_loads(sim, boundary, axis, side)
        assert np.array_equal(ext[:, axis] != 0, reference[:, axis] != 0)
        assert np.allclose(ext, reference, rtol=1e-12, atol=1e-14)
        # many cells' loads are shared by more than one sphere
        cell = boundary.grid(sim, axis)[0]
        loaded = ext[:, axis] != 0
        assert np.count_nonzero(loaded) > 1.1 * np.unique(cell[loaded]).size


def test_a_grain_of_the_other_face_is_not_pushed_along_this_face_at_a_notched_corner():
    # a cubic lattice without its column of corner spheres at x−, y−: the x− edge cell next to
    # the y− face holds only grains of the y− face, the outermost of them a grain diameter
    # inside the x− face; it would be pushed along the y− face
    n, d = (5, 4, 8), 0.004
    sim = lattice(n, d)
    s = sim.spheres
    keep = ~((s.pos[:, 0] < d) & (s.pos[:, 1] < d))
    notched = make_sim(s.pos[keep], s.radius[keep], box=((0.0, 0.0, 0.0), tuple(np.array(n) * d)))
    installed(notched)  # loads the faces with the walls as their positions
    s = notched.spheres
    on_y_face, on_x_face = s.pos[:, 1] < d, s.pos[:, 0] < d
    assert np.all(s.external[on_y_face, 0] <= 0) and np.all(s.external[on_x_face, 1] <= 0)  # x+, y+ only
    assert np.all(s.external[on_y_face, 1] > 0) and np.all(s.external[on_x_face, 0] > 0)
    # and the face still carries σ × its area, in the other cells
    h = n[2] * d
    x_minus = s.external[:, 0][s.external[:, 0] > 0]
    assert x_minus.sum() == pytest.approx(200e3 * n[1] * d * h, rel=1e-12)
    assert x_minus.size == (n[1] - 1) * n[2]


def test_the_loads_change_continuously_when_the_outermost_sphere_of_a_cell_changes():
    pos, radii, lo, hi = lattice_packing(8, 8, 14, radius=0.002, spread=0.1, seed=5)
    sim = make_sim(pos, radii, box=(lo, hi))
    boundary = installed(sim, equivalent_force=dict(cell_diameters=2.0))  # 2 × 2 outer spheres a cell
    boundary.apply(sim)
    faces = boundary.faces_at, boundary.faces_mid
    s = sim.spheres
    ext, _ = face_loads(sim, boundary, 0, 1.0)
    cell = boundary.grid(sim, 0)[0]
    # a cell of the x+ face, away from the y faces, whose load two spheres share; tie them, then
    # move the outermost by ±ε
    middle = np.abs(s.pos[:, 1] - 0.5 * (lo[1] + hi[1])) < 0.3 * (hi[1] - lo[1])
    c = next(c for c in np.unique(cell) if c >= 0 and np.count_nonzero(ext[(cell == c) & middle, 0]) >= 2)
    members = np.flatnonzero((cell == c) & (ext[:, 0] != 0) & middle)
    reach = s.pos[members, 0] + s.radius[members]
    first, second = members[np.argsort(reach)[::-1][:2]]
    s.pos[first, 0] -= (s.pos[first, 0] + s.radius[first]) - (s.pos[second, 0] + s.radius[second])
    eps = 1e-9 * boundary.cell
    loads = []
    for shift in (eps, -eps):
        s.pos[first, 0] += shift
        boundary.faces_at, boundary.faces_mid = faces
        boundary.apply(sim)
        loads.append(s.external.copy())
        s.pos[first, 0] -= shift
    cell_load = -ext[members, 0].sum()
    # the outermost sphere changed; the loads moved by about ε/δ of the cell's load, not by all of it
    assert loads[0][first, 0] < loads[0][second, 0] < 0 and loads[1][second, 0] < loads[1][first, 0] < 0
    assert np.abs(loads[0] - loads[1]).max() < 10 * eps / boundary.depth * cell_load
    # and a tiny move of any sphere moves its cell's loads by a tiny amount
    rng = np.random.default_rng(2)
    boundary.faces_at, boundary.faces_mid = faces
    boundary.apply(sim)
    before = s.external.copy()
    for i in rng.choice(np.flatnonzero(before[:, 0] != 0), 20, replace=False):
        s.pos[i] += rng.normal(0.0, eps, 3)
    boundary.faces_at, boundary.faces_mid = faces
    boundary.apply(sim)
    assert 0 < np.abs(s.external - before).max() < 1e-6 * cell_load


@pytest.mark.parametrize("kind", ["triaxial", "true_triaxial", "plane_strain"])
@pytest.mark.parametrize("cell", [1.0, 1.5])
def test_the_column_volume_of_a_cubic_lattice_is_its_box(kind, cell):
    n, d = (5, 4, 8), 0.004
    sim = lattice(n, d)
    box = np.array(n) * d
    extra = dict(stress_y=100e3) if kind == "true_triaxial" else {}
    boundary = installed(sim, type=kind, equivalent_force=dict(cell_diameters=cell), **extra)
    for size in (boundary.raw_size(sim), boundary.extent(sim)):
        assert size == pytest.approx(box, rel=1e-12)
    boundary.apply(sim)  # the free faces now at the median outermost surfaces: the same planes
    lateral = boundary.lateral(sim)
    assert lateral.size == pytest.approx(box, rel=1e-12)
    assert lateral.volume == pytest.approx(np.prod(box), rel=1e-12)
    assert boundary.volume0 == pytest.approx(np.prod(box), rel=1e-12)


def test_the_column_volume_follows_a_stepped_face():
    # plane strain: the x+ layer of the upper half is missing, V = N·d³, the width 4.5 layers
    n, d = (5, 4, 8), 0.004
    sim = lattice(n, d)
    s = sim.spheres
    keep = ~((s.pos[:, 0] > 4 * d) & (s.pos[:, 2] > 4 * d))
    stepped = make_sim(s.pos[keep], s.radius[keep], box=((0.0, 0.0, 0.0), tuple(np.array(n) * d)))
    boundary = installed(stepped, type="plane_strain")
    for _ in range(2):  # on the walls, then on the faces found
        size = boundary.raw_size(stepped)
        assert size == pytest.approx([4.5 * d, 4 * d, 8 * d], rel=1e-12)
        assert np.prod(size) == pytest.approx(np.count_nonzero(keep) * d ** 3, rel=1e-12)
        boundary.apply(stepped)


def test_the_rows_follow_a_sample_wider_at_the_top_in_load_and_volume():
    # a cubic lattice 4 grains deep in its lower half and 5 in its upper half: each row of the x
    # faces carries σ × its own width × its height, and the column volume is N·d³
    n, d = (5, 5, 8), 0.004
    sim = lattice(n, d)
    s = sim.spheres
    keep = ~((s.pos[:, 1] > 4 * d) & (s.pos[:, 2] < 4 * d))
    wider = make_sim(s.pos[keep], s.radius[keep], box=((0.0, 0.0, 0.0), tuple(np.array(n) * d)))
    boundary = installed(wider)
    boundary.apply(wider)  # the y faces found row by row
    lo, hi = boundary.faces_at[1]
    assert hi - lo == pytest.approx(np.where(np.arange(8) < 4, 4 * d, 5 * d), rel=1e-12)
    s = wider.spheres
    row = np.floor(s.pos[:, 2] / d).astype(int)
    x_plus = np.bincount(row, np.minimum(s.external[:, 0], 0.0), minlength=8)
    assert x_plus == pytest.approx(-200e3 * (hi - lo) * d, rel=1e-12)
    size = boundary.raw_size(wider)
    assert size == pytest.approx([5 * d, 4.5 * d, 8 * d], rel=1e-12)
    assert np.prod(size) == pytest.approx(np.count_nonzero(keep) * d ** 3, rel=1e-12)


def test_a_bad_depth_names_the_key_value_and_what_is_allowed():
    for value in (0.0, -0.5):
        with pytest.raises(SpecError) as info:
            run_spec({"sample": {"file": "sample.h5"}, "test": {"equivalent_force": {"depth_diameters": value}}})
        assert info.value.key == "test.equivalent_force.depth_diameters"
        assert f"= {value!r}" in str(info.value) and "greater than 0" in str(info.value)


def test_equivalent_force_boundary_loads_each_face_with_sigma3_times_its_area(sample):
    sim = load(sample)
    test = setup_test(sim, TestSpec(boundary="equivalent_force"))  # loads the faces as it installs
    boundary = test.boundary
    faces_at = dict(boundary.faces_at)
    boundary.apply(sim)
    s, w = sim.spheres, sim.walls
    h = w.pos[w.index("z+")] - w.pos[w.index("z-")]
    for axis in (0, 1):
        lo, hi = faces_at[1 - axis]  # across the other faces, row by row, as they were at the update
        area = np.mean(hi - lo) * h
        loaded = s.external[:, axis]
        assert loaded[loaded < 0].sum() == pytest.approx(-200e3 * area, rel=1e-12)  # the + face, pushed in
        assert loaded[loaded > 0].sum() == pytest.approx(200e3 * area, rel=1e-12)
        # on the outer particles only
        out = np.flatnonzero(loaded < 0)
        assert np.all(s.pos[out, axis] + s.radius[out] > np.median(s.pos[:, axis]))
    assert np.all(s.external[:, 2] == 0)


def test_the_volume_at_the_start_of_the_test_is_the_seated_samples(sample):
    sim = load(sample)
    box = sim.walls.extent()
    test = setup_test(sim, TestSpec(boundary="equivalent_force", equivalent_force={"seating_steps": 1000}))
    attach_recorders(test, 1000, 0.0025)
    row = {k: v[0] for k, v in test.history.items()}
    assert row["volumetric_strain"] == pytest.approx(0.0, abs=1e-12)
    # V0 is the seated sample's, not the walls' box
    volume = test.boundary.lateral(sim).volume
    assert test.boundary.volume0 == pytest.approx(volume, rel=1e-12) and abs(volume / np.prod(box) - 1) > 1e-3
    assert row["porosity"] == pytest.approx(1 - solid_volume(sim.spheres, sim.clumps) / volume, rel=1e-12)
    assert row["stress_x"] == row["stress_y"] == 200e3


def run_threads(sample, threads):
    use_threads(threads)
    sim = load(sample)
    test = setup_test(sim, TestSpec(boundary="equivalent_force", equivalent_force={"seating_steps": 300}))
    attach_recorders(test, 100, 0.0025)
    sim.run(600)
    return sim, test


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_one_and_two_threads_identical(sample, restore_threads):
    (one, t1), (two, t2) = run_threads(sample, 1), run_threads(sample, 2)
    for name in ("pos", "vel", "external"):
        assert np.array_equal(one.spheres.by_id(name), two.spheres.by_id(name)), name
    assert t1.history["volumetric_strain"] == t2.history["volumetric_strain"]
    assert np.abs(one.spheres.external).max() > 0


def test_an_equivalent_force_test_continues_bit_for_bit_from_a_checkpoint(sample, tmp_path):
    spec = TestSpec(boundary="equivalent_force", equivalent_force={"seating_steps": 200, "every_steps": 7})
    (sim, test), (again, resumed) = run_and_resume(load(sample), spec, 503, 600, tmp_path / "check.h5")
    for name in ("pos", "vel", "angvel", "external"):
        assert np.array_equal(sim.spheres.by_id(name), again.spheres.by_id(name))
    assert resumed.history["volumetric_strain"] == test.history["volumetric_strain"]
    assert len(test.history["volumetric_strain"]) > 8
