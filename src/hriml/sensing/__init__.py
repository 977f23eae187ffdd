"""Camera geometry and the simulated thermal + depth sensing rig of the seed (§II).

- ``frames``: named frames and rigid transforms (``RigidTransform``, ``FRAMES``);
- ``pinhole``: intrinsics, projection and Eq. 6 back-projection (``Intrinsics``, ``back_project``, the
  default ``OPTRIS_PI450`` thermal and ``ASTRA_S_DEPTH`` depth sensors);
- ``homography``: the seed's pseudo-inverse thermal->depth pixel mapping (Eqs. 2-5) and the normalised DLT;
- ``depth``: body capsules, ray casting and the depth sensor's noise (``read_depth``);
- ``rig``: ``ThermalDepthRig`` (calibrate, observe) with its detector rate, lag and noise.
"""

from hriml.sensing.depth import (
    DEFAULT_RADII,
    DepthNoise,
    PlaneBackground,
    body_capsules,
    capsule_names,
    ray_capsule_hits,
    read_depth,
)
from hriml.sensing.frames import FRAMES, RigidTransform
from hriml.sensing.homography import (
    DegenerateCorrespondencesError,
    apply_homography,
    compare_fits,
    fit_dlt,
    fit_pseudo_inverse,
    transfer_errors,
)
from hriml.sensing.pinhole import ASTRA_S_DEPTH, OPTRIS_PI450, Intrinsics, back_project
from hriml.sensing.rig import (
    CalibrationReport,
    DetectorModel,
    Observation,
    ThermalDepthRig,
    default_thermal_from_depth,
    default_world_from_thermal,
)

__all__ = [
    "ASTRA_S_DEPTH",
    "DEFAULT_RADII",
    "FRAMES",
    "OPTRIS_PI450",
    "CalibrationReport",
    "DegenerateCorrespondencesError",
    "DepthNoise",
    "DetectorModel",
    "Intrinsics",
    "Observation",
    "PlaneBackground",
    "RigidTransform",
    "ThermalDepthRig",
    "apply_homography",
    "back_project",
    "body_capsules",
    "capsule_names",
    "compare_fits",
    "default_thermal_from_depth",
    "default_world_from_thermal",
    "fit_dlt",
    "fit_pseudo_inverse",
    "ray_capsule_hits",
    "read_depth",
    "transfer_errors",
]
