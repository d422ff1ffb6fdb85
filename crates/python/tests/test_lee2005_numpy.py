"""`mg.predict(..., "lee2005")` against an independent, brute-force NumPy implementation of
Lee, Varshney and Jacobs 2005 ("Mesh saliency", SIGGRAPH), written from the papers:

* C(v) = |H(v)|, the mean curvature of Meyer, Desbrun, Schroeder and Barr 2003 ("Discrete
  differential-geometry operators for triangulated 2-manifolds"): the cotangent formula
  K(v) = 1 / (2 A_mixed) sum_j (cot a_vj + cot b_vj)(x_v - x_j) = 2 H n, |H| = |K| / 2, with
  A_mixed the Voronoi area in non-obtuse triangles and half (at the obtuse corner) or a quarter
  (elsewhere) of an obtuse triangle's area (their Fig. 4).
* G(C, v, s), the Gaussian-weighted average of C over the vertices within 2 s of v (Eq. 1), and
  S_i(v) = |G(C, v, s_i) - G(C, v, 2 s_i)| at s_i = i * eps * (bounding-box diagonal) (Eq. 2).
* Itti's non-linear normalization of each S_i: scaled to [0, 1], times (M - m)^2 with M = 1 the
  global maximum and m the mean of the other local maxima (Section 3), summed over the scales.

meshgaze's conventions on top of the paper (crates/predict): boundary vertices, where H is
undefined, take no part in any average (they still get a saliency); an average over no vertex is
0; a local maximum is a positive vertex at least as high as its whole 1-ring; the sum is min-max
scaled to [0, 1]. Distances here are exact pairwise ones in float64, no spatial index.
"""

import numpy as np
import pytest

import meshgaze as mg

# Per-vertex agreement required between the Rust map (float32) and this one.
TOL = 1e-4


# --- meshes, built here -------------------------------------------------------------------


def bumped_grid(n: int = 20, seed: int = 3):
    """A jittered (n + 1)^2 grid over [-0.5, 0.5]^2 with two Gaussian bumps and a ridge: an
    open mesh, so it has a boundary. Diagonals alternate, so the triangles are not all alike."""
    rng = np.random.default_rng(seed)
    t = np.linspace(-0.5, 0.5, n + 1)
    x, y = np.meshgrid(t, t, indexing="ij")
    h = 1.0 / n
    x = x + rng.uniform(-0.2, 0.2, x.shape) * h
    y = y + rng.uniform(-0.2, 0.2, y.shape) * h
    z = (
        0.25 * np.exp(-((x - 0.15) ** 2 + (y - 0.1) ** 2) / (2 * 0.08**2))
        - 0.12 * np.exp(-((x + 0.2) ** 2 + (y + 0.2) ** 2) / (2 * 0.12**2))
        + 0.04 * np.sin(6.0 * x + 2.0 * y)
    )
    v = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    faces = []
    for i in range(n):
        for j in range(n):
            a, b = i * (n + 1) + j, (i + 1) * (n + 1) + j
            c, d = b + 1, a + 1
            if (i + j) % 2:
                faces += [[a, b, c], [a, c, d]]
            else:
                faces += [[a, b, d], [b, c, d]]
    return v.astype(np.float32), np.asarray(faces, dtype=np.uint32)


def icosphere(subdivisions: int = 3):
    """The unit icosphere (642 vertices at 3 subdivisions): closed, no boundary."""
    p = (1.0 + 5.0**0.5) / 2.0
    v = [[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p],
         [0, -1, -p], [0, 1, -p], [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    v = [np.asarray(x, dtype=np.float64) / np.linalg.norm(x) for x in v]
    for _ in range(subdivisions):
        mid: dict = {}

        def midpoint(a: int, b: int, mid: dict = mid) -> int:
            key = (min(a, b), max(a, b))
            if key not in mid:
                m = v[a] + v[b]
                v.append(m / np.linalg.norm(m))
                mid[key] = len(v) - 1
            return mid[key]

        nf = []
        for a, b, c in f:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = nf
    return np.asarray(v), np.asarray(f, dtype=np.uint32)


def bumped_sphere(seed: int = 5):
    """The icosphere pushed out by a Gaussian bump and dented by a smaller one, its vertices
    jittered so that no two distances are alike."""
    v, f = icosphere(3)
    v = v + np.random.default_rng(seed).uniform(-0.01, 0.01, v.shape)
    bump = 0.35 * np.exp(-np.sum((v - [0.0, 0.0, 1.0]) ** 2, axis=1) / (2 * 0.3**2))
    dent = 0.15 * np.exp(-np.sum((v - [0.8, 0.6, 0.0]) ** 2, axis=1) / (2 * 0.2**2))
    return (v * (1.0 + bump - dent)[:, None]).astype(np.float32), f


# --- the reference ------------------------------------------------------------------------


def boundary_mask(n: int, faces: np.ndarray) -> np.ndarray:
    """Vertices on an edge used by one face only."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64), axis=1)
    uniq, count = np.unique(e, axis=0, return_counts=True)
    out = np.zeros(n, dtype=bool)
    out[uniq[count == 1].ravel()] = True
    return out


def one_ring(n: int, faces: np.ndarray) -> np.ndarray:
    """(V, V) adjacency over the mesh edges."""
    adj = np.zeros((n, n), dtype=bool)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        adj[faces[:, a], faces[:, b]] = True
        adj[faces[:, b], faces[:, a]] = True
    return adj


def mean_curvature(x: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """|H| per vertex (Meyer et al. 2003): for each corner, the cotangent of its angle weights
    the opposite edge; A_mixed per Meyer's Fig. 4."""
    x = x.astype(np.float64)
    n = len(x)
    k_sum = np.zeros((n, 3))
    area = np.zeros(n)
    tri = x[faces]  # (F, 3 corners, 3)
    face_area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    cot = np.empty((len(faces), 3))
    obtuse = np.empty((len(faces), 3), dtype=bool)
    for c in range(3):
        u = tri[:, (c + 1) % 3] - tri[:, c]
        w = tri[:, (c + 2) % 3] - tri[:, c]
        dot = np.sum(u * w, axis=1)
        cot[:, c] = dot / np.linalg.norm(np.cross(u, w), axis=1)
        obtuse[:, c] = dot < 0.0
    any_obtuse = obtuse.any(axis=1)
    for c in range(3):
        i = faces[:, c]
        xi, xj, xk = tri[:, c], tri[:, (c + 1) % 3], tri[:, (c + 2) % 3]
        # Corner i's share of the sum over its edges (i, j) and (i, k): the angle at k faces
        # (i, j), the angle at j faces (i, k).
        cot_k, cot_j = cot[:, (c + 2) % 3], cot[:, (c + 1) % 3]
        np.add.at(k_sum, i, cot_k[:, None] * (xi - xj) + cot_j[:, None] * (xi - xk))
        voronoi = (np.sum((xi - xj) ** 2, axis=1) * cot_k + np.sum((xi - xk) ** 2, axis=1) * cot_j) / 8.0
        mixed = np.where(any_obtuse, np.where(obtuse[:, c], face_area / 2.0, face_area / 4.0), voronoi)
        np.add.at(area, i, mixed)
    kn = np.linalg.norm(k_sum, axis=1) / (2.0 * np.where(area > 0, area, 1.0))
    return np.where(area > 0, kn / 2.0, 0.0)


def gaussian_average(c, d2, sources, sigma):
    """G(C, v, sigma): C over the source vertices within 2 sigma, Gaussian-weighted (Eq. 1)."""
    w = np.exp(-d2 / (2.0 * sigma**2)) * ((d2 <= 4.0 * sigma**2) & sources[None, :])
    total = w.sum(axis=1)
    return np.where(total > 0, (w @ c) / np.where(total > 0, total, 1.0), 0.0)


def itti(s, adj, check_ties=True):
    """Scaled to [0, 1], times (1 - mean of the local maxima below the global one)^2."""
    if s.max() <= 0:
        return np.zeros_like(s)
    u = s / s.max()
    ring_max = np.where(adj, u[None, :], -np.inf).max(axis=1)
    # A vertex level with its highest neighbour (two mirror vertices seeing only each other, at
    # a sigma below the edge length) is a local maximum or not by rounding alone, and the Rust
    # side's float32 distances round differently: such a setting cannot be compared.
    tie = (u > 0) & (np.abs(u - ring_max) <= 1e-6)
    assert not (check_ties and tie.any()), f"{tie.sum()} vertices tie with their 1-ring's maximum: pick another setting"
    peaks = u[(u > 0) & (u >= ring_max) & adj.any(axis=1)]
    others = peaks[peaks < 1.0]
    m = others.mean() if len(others) else 0.0
    return u * (1.0 - m) ** 2


def minmax(a):
    return (a - a.min()) / (a.max() - a.min())


def pairwise_d2(x):
    x = x.astype(np.float64)
    return np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1)


def diagonal(x):
    x = x.astype(np.float64)
    return float(np.linalg.norm(x.max(axis=0) - x.min(axis=0)))


def lee2005(x, faces, epsilon=0.003, scales=(2, 3, 4, 5, 6), check_ties=True):
    n = len(x)
    c = mean_curvature(x, faces)
    sources = ~boundary_mask(n, faces)
    adj = one_ring(n, faces)
    d2 = pairwise_d2(x)
    total = np.zeros(n)
    for i in scales:
        s = i * epsilon * diagonal(x)
        total += itti(np.abs(gaussian_average(c, d2, sources, s) - gaussian_average(c, d2, sources, 2 * s)), adj, check_ties)
    return minmax(total)


def assert_no_distance_on_a_cutoff(x, radii):
    """The Rust side compares float32 distances with the radii; a vertex pair within 1e-6
    (relative) of one would make membership a matter of rounding, not of the definition."""
    d = np.sqrt(pairwise_d2(x))
    for r in radii:
        close = np.abs(d / r - 1.0) < 1e-6
        assert not close.any(), f"a vertex pair lies on the cutoff {r}: pick another mesh"


# --- the tests ----------------------------------------------------------------------------

MESHES = {"grid": bumped_grid, "sphere": bumped_sphere}
# (epsilon, scales) of the full comparison. At the paper's eps a mesh of a few hundred vertices has
# edges longer than 2 sigma: the fine averages hold one vertex, mirror pairs tie and Itti's local
# maxima depend on rounding (the tie check refuses it), so eps is larger here, which is the
# paper's eps on a mesh some ten times denser; the paper's eps is checked scale by scale below.
SETTINGS = [(0.009, (2, 3, 4, 5, 6)), (0.025, (2, 3, 4, 5, 6)), (0.025, (3, 5))]


@pytest.fixture(scope="module", params=sorted(MESHES))
def mesh(request):
    v, f = MESHES[request.param]()
    m = mg.Mesh.from_arrays(v, f)
    # The reference reads the mesh meshgaze holds (float32 positions, faces as oriented).
    return m, np.asarray(m.vertices), np.asarray(m.faces).astype(np.int64)


def test_the_reference_curvature_is_the_inverse_radius_on_a_sphere():
    for r in (0.5, 2.0):
        v, f = icosphere(4)
        h = mean_curvature(r * v, f.astype(np.int64))
        assert abs(h.mean() * r - 1.0) < 0.01
        assert np.abs(h * r - 1.0).max() < 0.05


def test_the_grid_has_a_boundary_and_the_sphere_none():
    v, f = bumped_grid()
    assert boundary_mask(len(v), f.astype(np.int64)).sum() == 4 * 20
    v, f = bumped_sphere()
    assert not boundary_mask(len(v), f.astype(np.int64)).any()


@pytest.mark.parametrize("epsilon", [1e-6, 0.003, 0.02])
def test_smoothed_curvature_matches_meyer_mean_curvature(mesh, epsilon):
    """`curvature` is |H| averaged at 3 eps; at eps -> 0 the average holds the vertex alone, so
    the map is |H| itself, min-max scaled (0 on the boundary, which takes no part)."""
    m, x, f = mesh
    c = mean_curvature(x, f)
    sources = ~boundary_mask(len(x), f)
    sigma = 3 * epsilon * diagonal(x)
    assert_no_distance_on_a_cutoff(x, [2 * sigma])
    want = minmax(gaussian_average(c, pairwise_d2(x), sources, sigma))
    if epsilon == 1e-6:
        assert np.array_equal(want, minmax(np.where(sources, c, 0.0)))
    got = mg.predict(m, "curvature", epsilon=epsilon)
    assert got.shape == want.shape
    worst = np.abs(got - want).max()
    assert worst < TOL, f"worst |difference| {worst}"


def compare_lee2005(m, x, f, epsilon, scales, check_ties=True):
    diag = diagonal(x)
    assert_no_distance_on_a_cutoff(x, [k * i * epsilon * diag for i in scales for k in (2, 4)])
    want = lee2005(x, f, epsilon, scales, check_ties)
    got = mg.predict(m, "lee2005", epsilon=epsilon, scales=scales)
    assert got.dtype == np.float32 and got.shape == want.shape
    worst = np.abs(got - want).max()
    assert worst < TOL, f"worst |difference| {worst} at vertex {np.abs(got - want).argmax()}"
    return want


@pytest.mark.parametrize("epsilon,scales", SETTINGS)
def test_lee2005_matches_the_numpy_reference(mesh, epsilon, scales):
    want = compare_lee2005(*mesh, epsilon, scales)
    # Not a constant or degenerate map: the comparison means something.
    assert want.std() > 0.05 and (want > 0.2).mean() > 0.02


@pytest.mark.parametrize("scale", [3, 4, 5, 6])
def test_each_scale_at_the_papers_epsilon_matches(mesh, scale):
    """One scale at eps = 0.3%: min-max scaling takes Itti's gain out, so the ties above do not
    matter and |G(s) - G(2 s)| itself is compared (scale 2 is all zeros on these meshes)."""
    want = compare_lee2005(*mesh, 0.003, (scale,), check_ties=False)
    assert want.std() > 0.01
