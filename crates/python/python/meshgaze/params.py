"""Parameter sets of the pipeline, with the paper's defaults.

Each dataclass mirrors one of the library's serde parameter types field for field (the test
suite checks that every default equals the Rust ``Default``); ``to_json`` is what the native
module reads, so an out-of-range value is refused by the library's own ``check`` with its
message.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple, Type, TypeVar

T = TypeVar("T", bound="_Params")


def _is_finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


class _Params:
    """Common conversions of the parameter dataclasses."""

    def to_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)  # type: ignore[call-overload]

    def to_json(self) -> str:
        """The JSON the native module reads, after :meth:`check_types`."""
        self.check_types()
        return json.dumps(self.to_dict(), allow_nan=False)

    def check_types(self) -> None:
        """Raises :class:`meshgaze.ParameterError` naming a field whose value has the wrong
        type: integers are non-negative (the library's fields are unsigned), floats finite,
        lists of floats as long as the default. Ranges are the library's ``check``."""
        from meshgaze import ParameterError

        defaults = type(self)()
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value, default = getattr(self, f.name), getattr(defaults, f.name)
            kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
            if kind == "bool":
                ok = isinstance(value, bool)
                want = "True or False"
            elif kind == "int":
                ok = isinstance(value, int) and not isinstance(value, bool) and value >= 0
                want = "a non-negative integer"
            elif kind == "str":
                ok = isinstance(value, str)
                want = "a string"
            elif kind.startswith("List"):
                ok = (
                    isinstance(value, (list, tuple))
                    and len(value) == len(default)
                    and all(_is_finite(x) for x in value)
                )
                want = f"a list of {len(default)} finite numbers"
            elif kind.startswith("Optional"):
                ok = value is None or _is_finite(value)
                want = "None or a finite number"
            else:
                ok = _is_finite(value)
                want = "a finite number"
            if not ok:
                raise ParameterError(f"{f.name} must be {want}, got {value!r}")

    @classmethod
    def build(cls: Type[T], base: Optional[T] = None, **overrides: Any) -> T:
        """``base`` (or the defaults) with ``overrides`` applied; an unknown name raises
        :class:`meshgaze.ParameterError` naming it and the known ones."""
        from meshgaze import ParameterError

        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise ParameterError(
                f"unknown {cls.__name__} parameter(s) {', '.join(unknown)}; "
                f"known: {', '.join(sorted(names))}"
            )
        start = base if base is not None else cls()
        return dataclasses.replace(start, **overrides)  # type: ignore[type-var]


@dataclass
class SamplingParams(_Params):
    """View Cone Sampling (Eqs. 1-5) or Single Ray Sampling (METHOD, "View Cone Sampling")."""

    #: ``"vcs"`` (a bundle of rays in the foveal cone) or ``"srs"`` (the gaze ray alone).
    strategy: str = "vcs"
    #: N, rays per gaze sample for VCS.
    rays_per_sample: int = 100
    #: R_f, the foveal cone's apex angle in degrees; offsets stay below R_f / 2.
    view_cone_deg: float = 5.0
    #: sigma_1 of Eq. 1 in degrees; ``None`` means R_f / 6.
    sigma_deg: Optional[float] = None
    #: ``"halfnormal"`` (Eq. 1) or ``"bivariate"`` (isotropic 2-D Gaussian offsets).
    spread: str = "halfnormal"
    #: Eq. 5: keep a hit only if n_f . (-d) exceeds this.
    grazing_threshold: float = 0.1
    #: Test |n_f . d| instead, accepting back faces.
    two_sided: bool = False
    #: Seed of the per-sample random streams (results do not depend on the thread count).
    seed: int = 0


@dataclass
class DiffusionParams(_Params):
    """Step 3 of the ground truth: HCD (Eq. 9), the Euclidean baseline or Direct."""

    #: ``"hcd"``, ``"euclidean"`` or ``"direct"``.
    method: str = "hcd"
    #: HCD evaluation: ``"geodesic"`` (truncated geodesics, faithful to Eq. 9) or ``"heat"``.
    hcd_mode: str = "geodesic"
    #: sigma_2 as a fraction of the AABB diagonal.
    sigma: float = 0.02
    #: The kernel is cut at ``cutoff_sigmas * sigma``.
    cutoff_sigmas: float = 3.0
    #: Geodesic mode: cluster scale r in sigmas (0: one search per hit face).
    merge_radius_sigmas: float = 0.5
    #: Heat mode: linear solves with one factorisation.
    heat_steps: int = 4


@dataclass
class MapParams(_Params):
    """Steps 4-6: face-to-vertex mean (Eq. 10), Laplacian smoothing (Eq. 11), normalization,
    gamma and colour."""

    #: lambda of Eq. 11.
    smoothing_lambda: float = 0.5
    #: Iterations of Eq. 11.
    smoothing_iterations: int = 10
    #: Display gamma: colours show S^gamma.
    gamma: float = 0.5
    #: ``"jet"``, ``"turbo"``, ``"viridis"`` or ``"gray"``.
    colormap: str = "jet"


@dataclass
class MetricsParams(_Params):
    """The saliency metrics' parameters, the MIT benchmark's defaults."""

    #: Random splits of negatives averaged by AUC-Borji and the shuffled AUC.
    splits: int = 100
    #: Threshold step of AUC-Borji and the shuffled AUC.
    step: float = 0.1
    #: Regularizer of KL (MATLAB's eps).
    eps: float = 2.220446049250313e-16
    #: Seed of the random draws.
    seed: int = 0
    #: AUC-Judd's U(0, 1) * 1e-7 jitter, as the MIT code.
    judd_jitter: bool = True


@dataclass
class SimulatorParams(_Params):
    """The observer simulator, defaulting to the paper's protocol (22 observers, 25 s at
    90 Hz, turntable at 15 deg/s); every field is described in docs/simulator.md."""

    observers: int = 22
    duration_s: float = 25.0
    rate_hz: float = 90.0
    turntable_deg_s: float = 15.0
    seed: int = 0
    up_axis: str = "y"
    mesh_size_m: float = 0.8
    mesh_height_m: float = 1.2
    distance_m: List[float] = field(default_factory=lambda: [1.0, 2.0])
    area_m: float = 3.0
    eye_height_m: float = 1.65
    eye_height_sd_m: float = 0.07
    head_sway_m: float = 0.02
    head_rotation_jitter_deg: float = 1.5
    head_follow: float = 0.3
    head_lag_s: float = 0.2
    eye_offset_m: List[float] = field(default_factory=lambda: [0.0, 0.0, -0.08])
    fixation_median_ms: float = 250.0
    fixation_log_sigma: float = 0.45
    fixation_range_ms: List[float] = field(default_factory=lambda: [80.0, 2000.0])
    saccade_ms: List[float] = field(default_factory=lambda: [20.0, 60.0])
    saccade_ms_per_deg: float = 2.2
    tracker_noise_deg: float = 0.5
    calibration_error_deg: float = 0.5
    invalid_fraction: float = 0.02
    blink_ms: List[float] = field(default_factory=lambda: [100.0, 300.0])
    min_view_cos: float = 0.1
    view_cos_exponent: float = 1.0
    double_sided: bool = False
    target_tries: int = 64


#: The dataclass of each parameter set, by the name the native module's ``defaults`` uses.
PARAMETER_SETS: Dict[str, type] = {
    "sampling": SamplingParams,
    "diffusion": DiffusionParams,
    "map": MapParams,
    "metrics": MetricsParams,
    "simulator": SimulatorParams,
}

__all__: Tuple[str, ...] = (
    "SamplingParams",
    "DiffusionParams",
    "MapParams",
    "MetricsParams",
    "SimulatorParams",
    "PARAMETER_SETS",
)
