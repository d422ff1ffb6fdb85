"""Headset logs through read_recording: the rays of a Varjo log (values worked out in
crates/gaze/tests/formats.rs), the CLI's conversion of the same log, and the frame check."""

import json

import numpy as np
import pytest

import meshgaze as mg
from conftest import bumpy_sphere

VARJO = (
    "Frame;CaptureTime;LogTime;HMDPosition;HMDRotation;GazeStatus;CombinedGazeForward;CombinedGazePosition\n"
    "1;2000000000;0.1;(0.000, 1.600, 0.000);(0.000, 0.000, 0.000, 1.000);VALID;(0.000, 0.000, 1.000);(0.030, 0.000, 0.000)\n"
    "2;2005000000;0.2;(0.000, 1.600, 0.000);(0.000, 0.000, 0.000, 1.000);INVALID;;\n"
    "3;2010000000;0.3;(1.000, 1.600, 0.000);(0.000, 1.000, 0.000, 0.000);ADJUST;(0.600, 0.000, 0.800);(0.030, 0.000, 0.000)\n"
)


@pytest.fixture
def varjo(tmp_path):
    p = tmp_path / "P07.csv"
    p.write_text(VARJO)
    return p


def test_varjo_rays(varjo):
    rec = mg.read_recording(varjo, format="varjo")
    assert rec.subjects == ["P07"]
    assert np.allclose(rec.t, [0.0, 0.005, 0.010])
    rays = rec.world_rays
    assert np.allclose(rays[0], [0.03, 1.6, 0.0, 0.0, 0.0, 1.0])
    assert np.isnan(rays[1]).all()
    # 180 deg about y: (x, y, z) -> (-x, y, -z).
    assert np.allclose(rays[2], [0.97, 1.6, 0.0, -0.6, 0.0, -0.8])
    mm = mg.read_recording(varjo, format="varjo", units="mm", subject="S1")
    assert mm.subjects == ["S1"]
    assert np.allclose(mm.world_rays[2], [-0.029, 0.0016, 0.0, -0.6, 0.0, -0.8])


def test_varjo_equals_cli_convert(cli, varjo, tmp_path):
    out = tmp_path / "canonical.csv"
    cli("convert", "--from", "varjo", "--in", varjo, "--out", out)
    ours = mg.read_recording(varjo, format="varjo")
    theirs = mg.read_recording(out)
    assert np.allclose(ours.world_rays, theirs.world_rays, equal_nan=True, atol=1e-9)
    ours.save(tmp_path / "ours.csv")
    # The CLI's file starts with a provenance comment; the rows are the same bytes.
    rows = [line for line in out.read_text().splitlines(True) if not line.startswith("#")]
    assert (tmp_path / "ours.csv").read_text() == "".join(rows)


def test_frame_must_match_scene(varjo, tmp_path):
    """A Varjo log is in Unity's left-handed frame: a right-handed scene would mirror every
    ray, so sample refuses it, and accepts a scene that says handedness = "unity"."""
    v, f = bumpy_sphere(rings=8, segments=16)
    mesh = mg.Mesh.from_arrays(v, f)
    rec = mg.read_recording(varjo, format="varjo")
    with pytest.raises(mg.RecordingError, match="handedness"):
        mg.sample(mesh, rec)
    (tmp_path / "unity.toml").write_text('handedness = "unity"\n')
    hits = mg.sample(mesh, rec, scene=tmp_path / "unity.toml")
    assert hits.summary["samples_total"] == 3


def test_bad_convert_options(varjo):
    with pytest.raises(mg.ParameterError, match="eye_frame must be one of head, world"):
        mg.read_recording(varjo, format="varjo", eye_frame="nose")
    with pytest.raises(mg.ParameterError, match="pose_tolerance_ms"):
        mg.read_recording(varjo, format="varjo", pose_tolerance_ms=-1.0)
    with pytest.raises(mg.RecordingError, match="P07.csv: line 2"):
        mg.read_recording(varjo, format="pupil")


def test_profile_reads_as_the_format_does(varjo, tmp_path):
    """The built-in `varjo` profile is the `varjo` adapter written as a profile: the same rays;
    a profile file works the same way, and a log the profile does not fit is a located error."""
    by_format = mg.read_recording(varjo, format="varjo")
    by_profile = mg.read_recording(varjo, profile="varjo")
    assert np.array_equal(by_format.world_rays, by_profile.world_rays, equal_nan=True)
    assert np.array_equal(by_format.t, by_profile.t)
    check = json.loads(by_profile.self_check_json)
    assert check["samples"] == 3 and check["usable"] == 2
    assert check["source"] == "--profile varjo"
    lab = tmp_path / "lab.toml"
    lab.write_text(
        '[table]\ndelimiter = ";"\n[time]\ncolumn = "CaptureTime"\nunit = "ns"\n'
        '[head]\nframe = "unity"\nposition = "HMDPosition"\nrotation = { quaternion = "HMDRotation" }\n'
        '[gaze]\nspace = "head"\norigin = "CombinedGazePosition"\ndirection = "CombinedGazeForward"\n'
        'valid = { column = "GazeStatus", equals = ["VALID", "ADJUST"] }\n'
    )
    from_file = mg.read_recording(varjo, profile=str(lab))
    assert np.array_equal(from_file.world_rays, by_format.world_rays, equal_nan=True)
    lab.write_text(lab.read_text().replace('"CombinedGazeForward"', '"GazeForward"'))
    with pytest.raises(mg.RecordingError, match=r"line 1, column `GazeForward`.*lab.toml, line 13"):
        mg.read_recording(varjo, profile=str(lab))
    with pytest.raises(mg.ParameterError, match="not both"):
        mg.read_recording(varjo, format="varjo", profile="varjo")
