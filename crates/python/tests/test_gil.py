"""Heavy calls release the GIL: a Python thread keeps running while they work."""

import threading
import time

import numpy as np

import meshgaze as mg
from conftest import bumpy_sphere


def progress_during(call):
    """Runs `call` while a thread counts loop iterations; returns (iterations, seconds)."""
    count = [0]
    started = threading.Event()
    stop = threading.Event()

    def spin():
        started.set()
        while not stop.is_set():
            count[0] += 1

    t = threading.Thread(target=spin)
    t.start()
    started.wait()
    before = count[0]
    t0 = time.perf_counter()
    call()
    seconds = time.perf_counter() - t0
    during = count[0] - before
    stop.set()
    t.join()
    return during, seconds


def test_heavy_calls_release_the_gil():
    v, f = bumpy_sphere(rings=120, segments=240)
    mesh = mg.Mesh.from_arrays(v, f)
    sim = mg.simulate(mesh, observers=4, duration_s=6.0, seed=1)
    hits = mg.sample(mesh, sim.recording, sim.scene)
    calls = {
        "sample": lambda: mg.sample(mesh, sim.recording, sim.scene, rays_per_sample=400),
        "diffuse": lambda: mg.diffuse(mesh, hits, merge_radius_sigmas=0.0),
    }
    for name, call in calls.items():
        during, seconds = progress_during(call)
        assert seconds > 0.05, f"{name} took {seconds:.3f} s: too short to tell"
        # A held GIL would leave the thread only the interpreter's switch points inside the
        # call (none while Rust runs); released, it loops freely for the whole call.
        rate = during / seconds
        assert rate > 10_000, f"{name}: {during} iterations in {seconds:.3f} s"


def test_gil_held_reference():
    """The measure can fail: a pure-Python busy loop holding the GIL in the caller lets the
    thread run only at switch intervals, far fewer iterations per second than in parallel."""
    def busy():
        x = 0
        for i in range(3_000_000):
            x += i
        return x

    import sys
    old = sys.getswitchinterval()
    sys.setswitchinterval(1.0)
    try:
        during, seconds = progress_during(busy)
    finally:
        sys.setswitchinterval(old)
    assert during / seconds < 10_000
