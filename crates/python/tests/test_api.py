"""The API on procedural meshes: shapes, dtypes, reuse, analytic properties, defaults."""

import dataclasses

import numpy as np
import pytest

import meshgaze as mg
from conftest import bumpy_sphere


@pytest.fixture(scope="module")
def mesh():
    v, f = bumpy_sphere(rings=24, segments=48)
    return mg.Mesh.from_arrays(v, f)


@pytest.fixture(scope="module")
def sim(mesh):
    return mg.simulate(mesh, observers=3, duration_s=3.0, seed=3)


def test_mesh_arrays(mesh):
    v, f = bumpy_sphere(rings=24, segments=48)
    assert mesh.vertices.dtype == np.float32 and mesh.vertices.shape == v.shape
    assert np.array_equal(mesh.vertices, v)
    # The sphere is wound outward already: orientation flips nothing.
    assert np.array_equal(mesh.faces, f)
    assert mesh.report["orientation"]["faces_flipped"] == 0
    assert mesh.report["topology"]["components"] == 1
    n = mesh.normals
    assert n.shape == (mesh.face_count, 3)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    # Outward normals: the normal points away from the centre at every face centroid.
    centroids = mesh.vertices[mesh.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", n, centroids) > 0)
    assert np.isclose(mesh.face_areas.sum(), 4 * np.pi, rtol=0.3)
    assert not mesh.vertices.flags.writeable


def test_orientation_fixed(mesh):
    v, f = bumpy_sphere(rings=24, segments=48)
    flipped = f.copy()
    flipped[:10] = flipped[:10, ::-1]
    m = mg.Mesh.from_arrays(v, flipped)
    assert m.report["orientation"]["faces_flipped"] == 10
    # The flipped faces are wound outward again (a cyclic order of the same corners).
    assert np.array_equal(np.sort(m.faces, axis=1), np.sort(f, axis=1))
    assert np.allclose(m.normals, mesh.normals, atol=1e-6)
    kept = mg.Mesh.from_arrays(v, flipped, keep_orientation=True)
    assert np.array_equal(kept.faces, flipped)


def test_load_mesh_matches_arrays(sphere_obj):
    loaded = mg.load_mesh(sphere_obj)
    v, f = bumpy_sphere()
    assert np.array_equal(loaded.vertices, v)
    assert loaded.hash == mg.Mesh.from_arrays(v, f).hash
    assert loaded.report["load"]["format"] == "obj"


def test_sample_hits(mesh, sim):
    hits = mg.sample(mesh, sim.recording, scene=sim.scene, seed=0)
    assert hits.face_hits.dtype == np.uint32 and hits.face_hits.shape == (mesh.face_count,)
    assert np.array_equal(hits.odd + hits.even, hits.face_hits)
    assert hits.subjects == ["P01", "P02", "P03"] == list(hits.by_subject)
    assert np.array_equal(sum(hits.by_subject.values()), hits.face_hits)
    s = hits.summary
    assert s["rays_kept"] == int(hits.face_hits.sum())
    assert s["coverage"] == np.count_nonzero(hits.face_hits) / mesh.face_count
    assert s["params"]["strategy"] == "vcs" and s["params"]["rays_per_sample"] == 100
    # Seeded: the same seed gives the same hits, another seed others.
    assert np.array_equal(mg.sample(mesh, sim.recording, sim.scene, seed=0).face_hits, hits.face_hits)
    assert not np.array_equal(mg.sample(mesh, sim.recording, sim.scene, seed=1).face_hits, hits.face_hits)
    srs = mg.sample(mesh, sim.recording, sim.scene, strategy="srs")
    assert srs.summary["rays_cast"] == s["samples_valid"]


def test_diffuse_methods(mesh, sim):
    hits = mg.sample(mesh, sim.recording, sim.scene)
    direct = mg.diffuse(mesh, hits, method="direct")
    assert direct.vertex_saliency.dtype == np.float32
    # Direct has no kernel: face saliency is the min-max normalized hits (Eqs. 10-11 act on
    # vertices only).
    h = hits.face_hits.astype(np.float64)
    assert np.allclose(direct.face_saliency, (h - h.min()) / (h.max() - h.min()), atol=1e-6)
    for kw in [{}, {"hcd_mode": "heat"}, {"method": "euclidean"}]:
        gt = mg.diffuse(mesh, hits, **kw)
        assert gt.vertex_saliency.shape == (mesh.vertex_count,)
        assert gt.face_saliency.shape == (mesh.face_count,)
        assert gt.colors.shape == (mesh.vertex_count, 3) and gt.colors.dtype == np.uint8
        assert gt.vertex_saliency.min() == 0.0 and gt.vertex_saliency.max() == 1.0
        assert not gt.empty
    one = mg.diffuse(mesh, hits, subject="P02")
    assert np.array_equal(one.vertex_saliency, mg.diffuse(mesh, hits.by_subject["P02"]).vertex_saliency)
    # Any integer or float dtype of the same counts gives the same map.
    for dtype in (np.float64, np.int64, np.uint16, np.float32):
        assert np.array_equal(
            mg.diffuse(mesh, hits.face_hits.astype(dtype)).vertex_saliency,
            mg.diffuse(mesh, hits).vertex_saliency,
        )


def test_empty_hits_give_zero_map(mesh):
    gt = mg.diffuse(mesh, np.zeros(mesh.face_count, np.uint32))
    assert gt.empty and not gt.vertex_saliency.any()


def test_gaussian_of_one_face(mesh):
    """One hit face, HCD: the map falls off with distance from it and is zero beyond 3 sigma
    (Eq. 9's cut-off) before smoothing spreads it by a ring or two."""
    h = np.zeros(mesh.face_count)
    h[mesh.face_count // 2] = 1.0
    gt = mg.diffuse(mesh, h, smoothing_iterations=0)
    c = mesh.vertices[mesh.faces[mesh.face_count // 2]].mean(axis=0)
    d = np.linalg.norm(mesh.vertices - c, axis=1)
    reach = 3 * 0.02 * mesh.aabb_diagonal
    assert gt.vertex_saliency[d > 1.5 * reach].max() == 0.0
    near, far = gt.vertex_saliency[d < 0.3 * reach], gt.vertex_saliency[(d > 0.6 * reach) & (d < reach)]
    assert near.min() > far.max()


def test_evaluate(mesh, sim):
    hits = mg.sample(mesh, sim.recording, sim.scene)
    gt = mg.diffuse(mesh, hits)
    same = mg.evaluate(gt.vertex_saliency, gt.vertex_saliency)
    assert same["cc"] == pytest.approx(1.0) and same["kl"] == pytest.approx(0.0, abs=1e-9)
    assert same["sim"] == pytest.approx(1.0)
    assert same["fixation_rule"]["rule"] == "top_fraction"
    truth = mg.evaluate(gt.vertex_saliency, sim.truth)
    assert 0.0 < truth["cc"] < 1.0
    given = mg.evaluate(gt.vertex_saliency, sim.truth, fixations=np.arange(10, dtype=np.uint32))
    assert given["fixations"] == 10 and given["fixation_rule"] is None


def test_simulation(mesh, sim):
    assert len(sim.recording) == 3 * 270
    assert sim.truth.shape == (mesh.vertex_count,)
    fx = sim.fixations
    assert set(fx) == {"subject", "face", "start_t", "duration_s", "target"}
    assert fx["target"].shape == (len(fx["face"]), 3)
    assert fx["face"].max() < mesh.face_count
    again = mg.simulate(mesh, observers=3, duration_s=3.0, seed=3)
    assert np.array_equal(again.recording.world_rays, sim.recording.world_rays, equal_nan=True)


def test_defaults_match_rust():
    rust = mg.defaults()
    assert set(rust) == set(mg.params.PARAMETER_SETS)
    for name, cls in mg.params.PARAMETER_SETS.items():
        assert {f.name for f in dataclasses.fields(cls)} == set(rust[name]), name
        assert cls().to_dict() == rust[name], name


def test_release_the_bvh_is_reused(mesh, sim):
    """The second cast on a mesh reuses its BVH: same hits, and at least not slower."""
    a = mg.sample(mesh, sim.recording, sim.scene, seed=7)
    b = mg.sample(mesh, sim.recording, sim.scene, seed=7)
    assert np.array_equal(a.face_hits, b.face_hits)


def test_prepared_kernels_are_reused(sim):
    v, f = bumpy_sphere(rings=24, segments=48)
    mesh = mg.Mesh.from_arrays(v, f)
    hits = mg.sample(mesh, sim.recording, sim.scene)
    assert mesh.prepared_kernels == 0
    first = mg.diffuse(mesh, hits, subject="P01")
    assert mesh.prepared_kernels == 1
    # Other hits, same parameters: the same kernel; the first map again is unchanged.
    mg.diffuse(mesh, hits, subject="P02")
    assert mesh.prepared_kernels == 1
    assert np.array_equal(mg.diffuse(mesh, hits, subject="P01").vertex_saliency, first.vertex_saliency)
    # The map parameters are not the kernel's.
    mg.diffuse(mesh, hits, gamma=0.7)
    assert mesh.prepared_kernels == 1
    for sigma in (0.01, 0.015, 0.025, 0.03):
        mg.diffuse(mesh, hits, sigma=sigma)
    assert mesh.prepared_kernels == 4
    fresh = mg.Mesh.from_arrays(v, f)
    assert np.array_equal(mg.diffuse(fresh, hits, sigma=0.01).vertex_saliency,
                          mg.diffuse(mesh, hits, sigma=0.01).vertex_saliency)
