"""Shared fixtures: procedural meshes written as OBJ, the CLI binary, and a simulated
recording made by the CLI (so the Python API and the CLI read the very same files)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]


def bumpy_sphere(rings: int = 40, segments: int = 80, bump: float = 0.15):
    """A UV sphere of radius about 1 with a few smooth bumps: (V, 3) float32, (F, 3) uint32,
    outward winding."""
    theta = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    v = np.concatenate([[[0.0, 1.0, 0.0]], ring, [[0.0, -1.0, 0.0]]])
    v *= (1.0 + bump * np.sin(3.0 * v[:, :1]) * np.cos(2.0 * v[:, 2:3]))
    faces = []
    m = segments
    for j in range(m):
        faces.append([0, 1 + (j + 1) % m, 1 + j])
    for i in range(rings - 2):
        for j in range(m):
            a, b = 1 + i * m + j, 1 + i * m + (j + 1) % m
            faces += [[a, b, b + m], [a, b + m, a + m]]
    last, base = len(v) - 1, 1 + (rings - 2) * m
    for j in range(m):
        faces.append([last, base + j, base + (j + 1) % m])
    return v.astype(np.float32), np.asarray(faces, dtype=np.uint32)


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """An OBJ whose coordinates parse back to exactly these float32 values."""
    with open(path, "w") as f:
        for x, y, z in vertices.astype(np.float32):
            f.write(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n")
        for a, b, c in faces.astype(np.int64) + 1:
            f.write(f"f {a} {b} {c}\n")
    return path


def find_cli() -> Path | None:
    env = os.environ.get("MESHGAZE_BIN")
    if env:
        return Path(env)
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    exe = target / "release" / "meshgaze"
    return exe if exe.exists() else None


@pytest.fixture(scope="session")
def cli():
    """A function running the meshgaze CLI (target/release/meshgaze or $MESHGAZE_BIN)."""
    exe = find_cli()
    if exe is None:
        pytest.skip("no meshgaze binary: run `cargo build --release` first or set MESHGAZE_BIN")

    def run(*args: object) -> str:
        out = subprocess.run(
            [str(exe), *map(str, args)], capture_output=True, text=True, check=False
        )
        assert out.returncode == 0, f"meshgaze {' '.join(map(str, args))}:\n{out.stderr}"
        return out.stdout

    return run


@pytest.fixture(scope="session")
def sphere_obj(tmp_path_factory) -> Path:
    v, f = bumpy_sphere()
    return write_obj(tmp_path_factory.mktemp("mesh") / "sphere.obj", v, f)


@pytest.fixture(scope="session")
def cli_sim(cli, sphere_obj, tmp_path_factory) -> Path:
    """`meshgaze simulate` on the sphere: recording.csv, scene.toml, truth.npy."""
    out = tmp_path_factory.mktemp("sim") / "sim"
    cli("simulate", "--mesh", sphere_obj, "--observers", 3, "--duration", 4, "--seed", 5, "--out", out)
    return out
