"""`mg.predict`: the classic predictors' per-vertex maps, shaped and bounded like a ground
truth, and their errors."""

import numpy as np
import pytest

import meshgaze as mg
from conftest import bumpy_sphere, write_obj


@pytest.fixture(scope="module")
def mesh(tmp_path_factory):
    v, f = bumpy_sphere(rings=20, segments=40)
    path = tmp_path_factory.mktemp("predict") / "ball.obj"
    write_obj(path, v, f)
    return mg.load_mesh(path)


def test_maps_have_one_value_per_vertex_in_the_unit_range(mesh):
    n = len(mesh.vertices)
    for method in ("lee2005", "curvature"):
        s = mg.predict(mesh, method)
        assert s.dtype == np.float32 and s.shape == (n,)
        assert s.min() == 0.0 and s.max() == 1.0, method
        assert not s.flags.writeable
    assert np.array_equal(mg.predict(mesh, "uniform"), np.ones(n, dtype=np.float32))
    # Lee 2005 at one scale differs from the five-scale sum; the same call is the same map.
    assert not np.array_equal(mg.predict(mesh, scales=[2]), mg.predict(mesh))
    assert np.array_equal(mg.predict(mesh), mg.predict(mesh))


def test_bad_methods_and_scales_are_parameter_errors(mesh):
    with pytest.raises(mg.ParameterError, match="one of lee2005, curvature, uniform"):
        mg.predict(mesh, "itti")
    with pytest.raises(mg.ParameterError, match="epsilon"):
        mg.predict(mesh, epsilon=0.0)
    with pytest.raises(mg.ParameterError, match="scales"):
        mg.predict(mesh, scales=[])


def test_a_model_that_is_not_one_is_an_input_error_naming_the_file(mesh, tmp_path):
    with pytest.raises(mg.InputError, match="missing.safetensors"):
        mg.predict(mesh, model=tmp_path / "missing.safetensors")
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a model")
    with pytest.raises(mg.InputError, match="junk.safetensors"):
        mg.predict(mesh, model=junk)
