"""Bad input raises a clear MeshgazeError subclass naming the problem, never crashes."""

import numpy as np
import pytest

import meshgaze as mg
from conftest import bumpy_sphere

V, F = bumpy_sphere(rings=10, segments=20)


@pytest.fixture(scope="module")
def mesh():
    return mg.Mesh.from_arrays(V, F)


def nan_at(v, i):
    v = v.copy()
    v[i] = np.nan
    return v


@pytest.mark.parametrize(
    "vertices,faces,error,match",
    [
        (V.astype(np.int32), F, mg.InputError, "float32 or float64, got dtype int32"),
        (V[:, :2].copy(), F, mg.InputError, r"shape \(n, 3\)"),
        (V.ravel(), F, mg.InputError, r"shape \(n, 3\)"),
        (np.asfortranarray(V), F, mg.InputError, "not C-contiguous"),
        (V[::2].copy(), F, mg.MeshError, "refers to vertex"),
        (nan_at(V, 7), F, mg.InputError, "row 7, column 0 is NaN"),
        (V, F.astype(np.float32), mg.InputError, "integer array"),
        (V, F[:, :2].copy(), mg.InputError, r"shape \(n, 3\)"),
        (V, F + len(V), mg.MeshError, f"refers to vertex {len(V)}"),
        (V, -F.astype(np.int64) - 1, mg.InputError, "indices in"),
        (V, np.zeros((0, 3), np.uint32), mg.MeshError, "empty"),
        ([[0.0, 0.0, 0.0]], F, mg.InputError, "must be a NumPy array"),
    ],
)
def test_bad_mesh_arrays(vertices, faces, error, match):
    with pytest.raises(error, match=match):
        mg.Mesh.from_arrays(vertices, faces)


def test_errors_are_meshgaze_errors():
    for cls in (mg.MeshError, mg.RecordingError, mg.SceneError, mg.ParameterError,
                mg.InputError, mg.SimulationError, mg.MetricsError, mg.BatchError):
        assert issubclass(cls, mg.MeshgazeError) and issubclass(cls, Exception)


def test_missing_files(tmp_path):
    with pytest.raises(mg.MeshError, match="cannot read file"):
        mg.load_mesh(tmp_path / "absent.ply")
    with pytest.raises(mg.MeshError, match="unknown mesh extension"):
        mg.load_mesh(tmp_path / "x.xyz")
    with pytest.raises(mg.RecordingError, match="absent.csv: cannot read file"):
        mg.read_recording(tmp_path / "absent.csv")
    with pytest.raises(mg.SceneError, match="cannot read file"):
        mg.Scene.load(tmp_path / "absent.toml")


def test_malformed_files(tmp_path):
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    with pytest.raises(mg.MeshError, match="bad.obj"):
        mg.load_mesh(tmp_path / "bad.obj")
    (tmp_path / "rec.csv").write_text("subject,t,origin_x\nP01,0,1\n")
    with pytest.raises(mg.RecordingError, match="missing column"):
        mg.read_recording(tmp_path / "rec.csv")
    (tmp_path / "scene.toml").write_text("mesh_size = -1\n")
    with pytest.raises(mg.SceneError, match="scene.toml"):
        mg.Scene.load(tmp_path / "scene.toml")
    with pytest.raises(mg.ParameterError, match="no_such_format"):
        mg.read_recording(tmp_path / "rec.csv", format="no_such_format")


@pytest.mark.parametrize(
    "hits,match",
    [
        (np.zeros(len(F) - 1), "values but the mesh has"),
        (np.full(len(F), np.nan), "element 0 is NaN"),
        (np.full(len(F), -1.0), "finite and >= 0"),
        (-np.ones(len(F), np.int32), "finite and >= 0"),
        (np.zeros((len(F), 1)), "must be 1-D"),
        (np.zeros(len(F), np.complex64), "integer or float"),
        (np.zeros(2 * len(F))[::2], "not C-contiguous"),
        ("hits", "NumPy array"),
    ],
)
def test_bad_hits(mesh, hits, match):
    with pytest.raises(mg.InputError, match=match):
        mg.diffuse(mesh, hits)


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"sigma": -1.0}, "sigma must be > 0"),
        ({"sigma": float("nan")}, "sigma must be a finite number"),
        ({"smoothing_lambda": 2.0}, "smoothing_lambda"),
        ({"method": "nope"}, "unknown variant"),
        ({"sigmaa": 0.1}, "unknown DiffusionParams parameter"),
        ({"method": "direct", "sigma": 0.1}, "would be ignored"),
        ({"method": "euclidean", "hcd_mode": "heat"}, "would be ignored"),
        ({"heat_steps": 3}, "would be ignored"),
        ({"heat_steps": "many", "hcd_mode": "heat"}, "heat_steps must be a non-negative integer"),
        ({"heat_steps": 0, "hcd_mode": "heat"}, "heat_steps must be at least 1"),
    ],
)
def test_bad_diffusion_params(mesh, kw, match):
    with pytest.raises(mg.ParameterError, match=match):
        mg.diffuse(mesh, np.ones(len(F)), **kw)


def test_bad_sampling(mesh, tmp_path):
    sim = mg.simulate(mesh, observers=1, duration_s=1.0)
    with pytest.raises(mg.ParameterError, match="rays_per_sample"):
        mg.sample(mesh, sim.recording, sim.scene, rays_per_sample=0)
    with pytest.raises(mg.ParameterError, match="would be ignored"):
        mg.sample(mesh, sim.recording, sim.scene, strategy="srs", rays_per_sample=10)
    with pytest.raises(mg.ParameterError, match="unknown variant"):
        mg.sample(mesh, sim.recording, sim.scene, strategy="cone")
    with pytest.raises(mg.ParameterError, match="seed"):
        mg.sample(mesh, sim.recording, sim.scene, seed=-1)
    with pytest.raises(mg.RecordingError, match="stimulus"):
        mg.sample(mesh, sim.recording, sim.scene, stimulus="bunny")
    with pytest.raises(TypeError):
        mg.sample(mesh, "not a recording")


def test_bad_simulation_and_metrics(mesh):
    with pytest.raises(mg.ParameterError, match="observers"):
        mg.simulate(mesh, observers=0)
    with pytest.raises(mg.SimulationError, match="zero at every vertex"):
        mg.simulate(mesh, truth=np.zeros(len(V), np.float32))
    with pytest.raises(mg.InputError, match="truth has"):
        mg.simulate(mesh, truth=np.ones(3, np.float32))
    a = np.linspace(0, 1, 50)
    with pytest.raises(mg.MetricsError, match="constant"):
        mg.evaluate(a, np.ones(50))
    with pytest.raises(mg.MetricsError):
        mg.evaluate(a, a[:-1])
    with pytest.raises(mg.ParameterError, match="splits"):
        mg.evaluate(a, a, splits=0)
    with pytest.raises(mg.InputError, match="element 3 is NaN"):
        mg.evaluate(nan_at(a, 3), a)
