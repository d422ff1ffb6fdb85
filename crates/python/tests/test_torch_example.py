"""examples/python/torch_dataset.py on exports laid out as a batch writes them."""

import importlib.util
import subprocess
import sys

import numpy as np
import pytest

import meshgaze as mg
from conftest import REPO, bumpy_sphere

EXAMPLE = REPO / "examples" / "python" / "torch_dataset.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("torch_dataset", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """Two items' exports made with the Python API, and a half-written one that is hidden."""
    root = tmp_path_factory.mktemp("batch")
    items = root / "items"
    items.mkdir()
    for k, rings in enumerate((10, 14)):
        v, f = bumpy_sphere(rings=rings, segments=2 * rings)
        mesh = mg.Mesh.from_arrays(v, f)
        sim = mg.simulate(mesh, observers=2, duration_s=1.0, seed=k)
        hits = mg.sample(mesh, sim.recording, sim.scene)
        arrays = {"vertices": mesh.vertices, "faces": mesh.faces}
        for p, kw in (("vcs_hcd", {}), ("vcs_euclidean", {"method": "euclidean"})):
            gt = mg.diffuse(mesh, hits, **kw)
            arrays[f"{p}/vertex_saliency"] = gt.vertex_saliency
            arrays[f"{p}/face_saliency"] = gt.face_saliency
            for s in hits.subjects:
                arrays[f"{p}/subjects/{s}"] = mg.diffuse(mesh, hits, subject=s, **kw).vertex_saliency
        arrays["truth/vertex_saliency"] = np.full(len(mesh.vertices), float(k), np.float32)
        np.savez(items / f"item{k}.npz", **arrays)
    (items / ".item2.npz.tmp").write_bytes(b"partial")
    (root / "folds.json").write_text('{"folds": 2, "seed": 0, "items": [["item0", 1], ["item1", 0]]}')
    return root


def test_dataset_without_torch(example, out):
    ds = example.SaliencyDataset(out, pipeline="vcs_euclidean", per_subject=True)
    assert len(ds) == 2
    item = ds[1]
    assert item["name"] == "item1"
    with np.load(out / "items" / "item1.npz") as z:
        if example.torch is None:
            assert np.array_equal(item["vertex_saliency"], z["vcs_euclidean/vertex_saliency"])
            assert item["subjects"].shape == (2, len(z["vertices"]))
        else:
            assert np.array_equal(item["vertex_saliency"].numpy(), z["vcs_euclidean/vertex_saliency"])
    assert item["subject_names"] == ["P01", "P02"]
    assert example.pipelines(out / "items" / "item0.npz") == ["vcs_euclidean", "vcs_hcd"]
    assert example.SaliencyDataset(out).pipeline == "vcs_euclidean"
    with pytest.raises(KeyError, match="no pipeline"):
        example.SaliencyDataset(out, pipeline="srs_direct")
    with pytest.raises(FileNotFoundError):
        example.SaliencyDataset(out / "items" / "nothing")


def test_script_runs(out):
    run = subprocess.run([sys.executable, str(EXAMPLE), str(out), "--per-subject"],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    assert "2 items, pipeline vcs_euclidean" in run.stdout
    assert "item0:" in run.stdout and "2 subjects" in run.stdout


def test_folds_and_truth(example, out):
    """The splits of folds.json, and the item's truth beside the pipelines' maps."""
    test = example.SaliencyDataset(out, fold=0, split="test")
    train = example.SaliencyDataset(out, fold=0, split="train")
    assert [p.stem for p in test.paths] == ["item1"]
    assert [p.stem for p in train.paths] == ["item0"]
    item = train[0]
    truth = item["truth"].numpy() if example.torch is not None else item["truth"]
    assert truth.shape == (len(item["vertices"]),) and float(truth.max()) == 0.0
    with pytest.raises(ValueError):
        example.SaliencyDataset(out, fold=0, split="validation")
    with pytest.raises(FileNotFoundError, match="folds.json"):
        example.SaliencyDataset(out / "items", fold=0)
