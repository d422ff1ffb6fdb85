"""The Python API and the CLI on the same files and seed: bit-identical arrays."""

import json

import numpy as np
import pytest

import meshgaze as mg


def npz(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def same(a, b):
    """Equal values and dtype."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)


@pytest.fixture(scope="module")
def inputs(sphere_obj, cli_sim):
    mesh = mg.load_mesh(sphere_obj)
    rec = mg.read_recording(cli_sim / "recording.csv")
    return mesh, rec, cli_sim / "scene.toml"


@pytest.mark.parametrize("strategy,seed", [("vcs", 0), ("vcs", 11), ("srs", 0)])
def test_sample_equals_cli(cli, inputs, sphere_obj, cli_sim, tmp_path, strategy, seed):
    mesh, rec, scene = inputs
    out = tmp_path / "hits"
    cli("sample", "--mesh", sphere_obj, "--gaze", cli_sim / "recording.csv", "--scene", scene,
        "--strategy", strategy, "--seed", seed, "--out", out)
    hits = mg.sample(mesh, rec, scene=scene, strategy=strategy, seed=seed)
    assert same(hits.face_hits, np.load(out / "face_hits.npy"))
    assert same(hits.odd, np.load(out / "face_hits_odd.npy"))
    assert same(hits.even, np.load(out / "face_hits_even.npy"))
    by = npz(out / "face_hits_by_subject.npz")
    assert list(by) == hits.subjects
    for name, h in hits.by_subject.items():
        assert same(h, by[name])
    summary = json.loads((out / "summary.json").read_text())
    for key in ("rays_cast", "rays_hit", "rays_kept", "samples_valid", "coverage", "params", "alignment"):
        assert hits.summary[key] == summary[key], key


@pytest.mark.parametrize(
    "method,flags,kw",
    [
        ("hcd", [], {}),
        ("hcd", ["--hcd-mode", "heat"], {"hcd_mode": "heat"}),
        ("euclidean", ["--sigma", "0.03"], {"sigma": 0.03}),
        ("direct", ["--smoothing-iterations", "3"], {"smoothing_iterations": 3}),
    ],
)
def test_diffuse_equals_cli(cli, inputs, sphere_obj, cli_sim, tmp_path, method, flags, kw):
    mesh, rec, scene = inputs
    hits_dir = tmp_path / "hits"
    cli("sample", "--mesh", sphere_obj, "--gaze", cli_sim / "recording.csv", "--scene", scene, "--out", hits_dir)
    gt_dir = tmp_path / "gt"
    cli("diffuse", "--mesh", sphere_obj, "--hits", hits_dir / "face_hits.npy", "--method", method, *flags, "--out", gt_dir)
    gt = mg.diffuse(mesh, mg.sample(mesh, rec, scene), method=method, **kw)
    assert same(gt.vertex_saliency, np.load(gt_dir / "vertex_saliency.npy"))
    assert same(gt.face_saliency, np.load(gt_dir / "face_saliency.npy"))
    # One subject of the .npz, as `diffuse --subject`.
    one = tmp_path / "one"
    cli("diffuse", "--mesh", sphere_obj, "--hits", hits_dir / "face_hits_by_subject.npz",
        "--subject", "P02", "--method", method, *flags, "--out", one)
    gt2 = mg.diffuse(mesh, mg.sample(mesh, rec, scene), method=method, subject="P02", **kw)
    assert same(gt2.vertex_saliency, np.load(one / "vertex_saliency.npy"))


def test_simulate_equals_cli(cli_sim, sphere_obj, tmp_path):
    sim = mg.simulate(mg.load_mesh(sphere_obj), observers=3, duration_s=4.0, seed=5)
    assert same(sim.truth, np.load(cli_sim / "truth.npy"))
    sim.recording.save(tmp_path / "recording.csv")
    assert (tmp_path / "recording.csv").read_bytes() == (cli_sim / "recording.csv").read_bytes()
    sim.scene.save(tmp_path / "scene.toml")
    assert (tmp_path / "scene.toml").read_text() == (cli_sim / "scene.toml").read_text()


def test_evaluate_equals_cli(cli, inputs, sphere_obj, cli_sim, tmp_path):
    mesh, rec, scene = inputs
    gt = mg.diffuse(mesh, mg.sample(mesh, rec, scene))
    pred = tmp_path / "pred.npy"
    np.save(pred, gt.vertex_saliency)
    cli("eval", "--mesh", sphere_obj, "--pred", pred, "--truth", cli_sim / "truth.npy", "--out", tmp_path / "m.json")
    record = json.loads((tmp_path / "m.json").read_text())
    ours = mg.evaluate(gt.vertex_saliency, np.load(cli_sim / "truth.npy"))
    assert record["fixations"]["rule"] == ours["fixation_rule"]["rule"]
    for k, v in record["metrics"].items():
        assert ours[k] == v, k
