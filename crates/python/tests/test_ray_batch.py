"""The Ray driver: a manifest run as Ray tasks on a local two-CPU Ray cluster gives the same
item folders, exports and index as `meshgaze batch`; a failing item is reported and the
others go on; a rerun skips what is done. The driver's scheduling is also tested with the
in-process executor (no Ray)."""

import json
from pathlib import Path

import numpy as np
import pytest

import meshgaze as mg
from meshgaze import ray_batch
from conftest import bumpy_sphere, write_obj

#: Index fields that measure time, not results.
TIMED = {"timings", "maps_s"}


def untimed(value):
    if isinstance(value, dict):
        return {k: untimed(v) for k, v in value.items() if k not in TIMED}
    if isinstance(value, list):
        return [untimed(v) for v in value]
    return value


@pytest.fixture(scope="module")
def manifest(cli, tmp_path_factory):
    """Three items on two meshes (one with per-subject maps), one item whose recording is
    missing, two pipelines."""
    d = tmp_path_factory.mktemp("dataset")
    for name, rings in (("ball", 16), ("pebble", 22)):
        v, f = bumpy_sphere(rings=rings, segments=2 * rings)
        write_obj(d / f"{name}.obj", v, f)
        cli("simulate", "--mesh", d / f"{name}.obj", "--observers", 3, "--duration", 2, "--seed", rings,
            "--out", d / f"sim_{name}")
    text = """
[[pipeline]]
sampling = { strategy = "vcs" }
diffusion = { method = "hcd", hcd_mode = "heat" }

[[pipeline]]
sampling = { strategy = "srs" }
diffusion = { method = "euclidean" }

[[item]]
name = "ball"
mesh = "ball.obj"
gaze = "sim_ball/recording.csv"
scene = "sim_ball/scene.toml"
per_subject_maps = true

[[item]]
name = "pebble"
mesh = "pebble.obj"
gaze = "sim_pebble/recording.csv"
scene = "sim_pebble/scene.toml"

[[item]]
name = "broken"
mesh = "ball.obj"
gaze = "no_such_recording.csv"

[[item]]
name = "ball_again"
mesh = "ball.obj"
gaze = "sim_ball/recording.csv"
scene = "sim_ball/scene.toml"
"""
    path = d / "dataset.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def cli_out(cli, manifest, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "out"
    try:
        cli("batch", "--manifest", manifest, "--out", out)
    except AssertionError:
        pass  # a failing item makes `meshgaze batch` exit non-zero; its index says why
    return out


def csv_untimed(path: Path):
    """The index's rows without its timing columns (`*_s`)."""
    rows = [line.split(",") for line in path.read_text().splitlines()]
    keep = [k for k, name in enumerate(rows[0]) if not name.endswith("_s")]
    return [[r[k] for k in keep] for r in rows]


def files(root: Path):
    return sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file())


def assert_same_outputs(ours: Path, cli_out: Path):
    assert files(ours) == files(cli_out)
    for rel in files(cli_out):
        a, b = (ours / rel), (cli_out / rel)
        if rel.suffix == ".json":
            assert untimed(json.loads(a.read_text())) == untimed(json.loads(b.read_text())), rel
        elif rel.name == "index.csv":
            assert csv_untimed(a) == csv_untimed(b)
        else:
            assert a.read_bytes() == b.read_bytes(), rel


def test_ray_driver_equals_cli(manifest, cli_out, tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        out = tmp_path / "ray"
        code = ray_batch.main(["--manifest", str(manifest), "--out", str(out)])
        assert code == 1  # one item fails
        assert_same_outputs(out, cli_out)
        index = json.loads((out / "index.json").read_text())
        by = {r["item"]: r for r in index["rows"]}
        assert [r["item"] for r in index["rows"]] == ["ball", "pebble", "broken", "ball_again"]
        assert by["broken"]["status"] == "failed" and "no_such_recording.csv" in by["broken"]["error"]
        assert {by[k]["status"] for k in ("ball", "pebble", "ball_again")} == {"done"}
        # Resumable: a second run skips every done item and keeps the index.
        report = ray_batch.drive(str(manifest), str(out), ray_batch.RayExecutor(), log=lambda _: None)
        statuses = {names: o["status"] for names, o in zip(ray_batch.items(str(manifest)), report["outcomes"])}
        assert statuses == {"ball": "skipped", "pebble": "skipped", "broken": "failed", "ball_again": "skipped"}
        assert_same_outputs(out, cli_out)
    finally:
        ray.shutdown()


def test_exports_hold_the_python_apis_maps(manifest, cli_out):
    """The exported maps are the Python API's maps of the same inputs."""
    d = manifest.parent
    mesh = mg.load_mesh(d / "ball.obj")
    hits = mg.sample(mesh, mg.read_recording(d / "sim_ball/recording.csv"), d / "sim_ball/scene.toml")
    gt = mg.diffuse(mesh, hits, hcd_mode="heat")
    with np.load(cli_out / "items" / "ball.npz") as z:
        assert np.array_equal(z["vcs_hcd/vertex_saliency"], gt.vertex_saliency)
        assert np.array_equal(z["vcs_hcd/subjects/P02"], mg.diffuse(mesh, hits, subject="P02", hcd_mode="heat").vertex_saliency)


def test_local_executor_and_lost_tasks(manifest, cli_out, tmp_path):
    out = tmp_path / "local"
    report = ray_batch.drive(str(manifest), str(out), ray_batch.LocalExecutor(2), log=lambda _: None)
    assert [o["status"] for o in report["outcomes"]] == ["built", "built", "failed", "built"]
    assert_same_outputs(out, cli_out)

    class Crashing(ray_batch.LocalExecutor):
        """Loses the task of item 1, as a node that dies would."""

        def map(self, fn, tasks, done):
            def run(manifest, index, out, force):
                if index == 1:
                    raise RuntimeError("node lost")
                return fn(manifest, index, out, force)

            super().map(run, tasks, done)

    lost = tmp_path / "lost"
    report = ray_batch.drive(str(manifest), str(lost), Crashing(2), log=lambda _: None)
    assert report["outcomes"][1] == {"status": "lost", "error": "RuntimeError: node lost"}
    rows = {r["item"]: r["status"] for r in report["index"]["rows"]}
    assert rows == {"ball": "done", "pebble": "pending", "broken": "failed", "ball_again": "done"}
    # Rerunning finishes the lost item and only it.
    again = ray_batch.drive(str(manifest), str(lost), ray_batch.LocalExecutor(2), log=lambda _: None)
    assert [o["status"] for o in again["outcomes"]] == ["skipped", "built", "failed", "skipped"]
    assert_same_outputs(lost, cli_out)


def test_bad_manifest(tmp_path):
    (tmp_path / "m.toml").write_text("[[item]]\nname = 'a'\nmesh = 'a.obj'\nwat = 1\n")
    with pytest.raises(mg.BatchError, match="wat"):
        ray_batch.items(str(tmp_path / "m.toml"))
    assert ray_batch.main(["--manifest", str(tmp_path / "m.toml"), "--out", str(tmp_path / "o"), "--local"]) == 2


def test_index_rows_name_the_hits_each_map_was_built_from(manifest, cli_out, tmp_path):
    """A row's pipelines carry the `built_from` record of their maps' summary.json: the hits
    folder beside them, its strategy and sampling parameters, and the recording cast."""
    out = tmp_path / "one"
    outcome = ray_batch.run_item(str(manifest), 1, str(out), False)
    assert outcome["status"] == "built"
    for p in outcome["row"]["pipelines"]:
        strategy = p["pipeline"][:3]
        source = p["built_from"]
        assert source["path"] == f"../hits_{strategy}"
        assert source["strategy"] == source["sampling"]["strategy"] == strategy
        assert source["recording"].endswith("sim_pebble/recording.csv")
        summary = json.loads((out / "items" / "pebble" / p["pipeline"] / "summary.json").read_text())
        assert summary["built_from"] == source
    index = ray_batch.rebuild_index(str(manifest), str(out))
    (row,) = [r for r in index["rows"] if r["item"] == "pebble"]
    assert row["pipelines"] == outcome["row"]["pipelines"]
