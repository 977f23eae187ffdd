"""One synthetic worker standing in front of a sensor rig, facing it: the calibration person of the seed's
thermal + depth rig (``hriml.sensing.ThermalDepthRig(calibration_motion=person_in_front)``) and the ground truth of
its tests. World frame = robot base, z up, metres.
"""

from __future__ import annotations

import numpy as np

from hriml.data.synthetic import generate_sequence, make_subjects
from hriml.skeleton import convert_layout

__all__ = ["person_in_front"]


def person_in_front(
    duration_s: float = 20.0,
    distance_m: float | None = None,
    lateral_m: float = 0.0,
    layout: str = "UPPER8",
    fps: float = 120.0,
    speed: str = "medium",
    seed: int | np.random.SeedSequence = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Synthetic motion of one worker standing in front of the rig, facing it: ``(t (T,), poses (T, J, 3))``.

    ``hriml.data.synthetic.generate_sequence`` for subject ``make_subjects(1, seed)``'s only subject, its
    random world placement undone and replaced: the worker's stance centre at world ``(lateral_m,
    distance_m, 0)`` (``None``: uniform in 1.2-1.8 m), facing -y (towards the rig and the robot base), poses
    converted to ``layout``. World frame = robot base, z up, metres.
    """
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    rng = np.random.default_rng(ss)
    subject = make_subjects(1, int(ss.generate_state(1)[0] % (2**31)))[0]
    seq = generate_sequence(subject, rng, speed=speed, duration_s=duration_s, fps=fps)
    d = rng.uniform(1.2, 1.8) if distance_m is None else float(distance_m)
    yaw, origin = seq.meta["world_yaw"], np.asarray(seq.meta["world_origin"], dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    local = (seq.poses.astype(np.float64) - origin) @ R  # undo poses = local R^T + origin
    face = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # yaw -90 deg: local +x -> world -y
    world = local @ face.T + np.array([lateral_m, d, 0.0])
    poses = convert_layout(world, "INHARD17", layout).astype(np.float32)
    return seq.times, poses
