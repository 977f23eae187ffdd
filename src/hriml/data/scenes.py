"""Synthetic multi-person scenes from one camera: the embedded default data of the 3D pose CNN (seed 002).

The multi-person 3D pose seed (002, §3.3, §5.1) trains a bottom-up CNN on CMU Panoptic images resized to
455 x 256, with 3D joints in the ``PANOPTIC15`` layout, and judges it by occlusion. Panoptic cannot be
downloaded here, so this module renders stick-figure people into a room seen by one camera:

- **People.** ``make_scene_sequence`` draws ``n_people`` (1-4) *different* subjects of
  :func:`hriml.data.synthetic.make_subjects`, each performing a :func:`generate_sequence` session, converted
  ``INHARD17`` -> ``PANOPTIC15`` (``nose`` = INHARD's head centre). Each person is re-placed: the mean
  pelvis position is moved to a random floor spot, with a random heading (yaw uniform in [-pi, pi)), such
  that in *every* frame the pelvis is 2-6 m in front of the camera (camera-frame depth ``Z``), projects
  inside the image with a margin of 5 % of its size, and is at least ``MIN_PELVIS_GAP_M`` = 0.6 m (floor
  distance) from every other person's pelvis. Drawn by rejection; an impossible request raises.
- **Camera** (``SceneCamera.default``): an ideal pinhole, 455 x 256, horizontal field of view 90 degrees
  (square pixels, so 58.7 degrees vertical; an assumption: the seed gives no intrinsics, and a wide lens
  keeps a standing adult in view down to 2 m). It stands at world ``(0, 0, 1.3)`` m looking at
  ``(0, 4, 0.9)`` (a 5.7 degree downward tilt), world frame z up, people in front along +y.
- **Room.** A floor (world ``z = 0``) and a back wall (world ``y = WALL_Y_M`` = 8 m, facing the camera); every
  ray of the field of view hits one of them, so the **depth image has no holes**: every pixel is a finite
  depth > 0 (metres, along the optical axis, like a depth sensor). Background pixels are marked by
  ``person_id == -1``, not by a depth value.
- **Bodies.** :func:`hriml.sensing.depth.body_capsules` (one capsule per ``PANOPTIC15`` bone plus the torso,
  default radii of ``DEFAULT_RADII``) plus a head sphere (``DEFAULT_RADII["head"]`` = 0.10 m) centred on
  the ``nose`` joint (which is INHARD's head centre). Rays are cast with the closed-form
  :func:`hriml.sensing.depth.ray_capsule_hits`, per capsule only over the pixels of its projected bounding
  box (the 8 corners of its 3D axis-aligned box, projected: conservative for a convex body in front of the
  camera), z-buffered over all people's capsules and the room.
- **Thermal-like intensity** (not a radiometric model): body ~1.0 varying by segment (head/neck 1.05,
  trunk 1.0, upper arms/thighs 0.95, forearms/shanks 0.9, others 0.95) minus 0.015 per metre of depth
  beyond 2 m, plus Gaussian noise (sd 0.02); background 0.2 (floor 0.23) plus noise (sd 0.03). Noise is a
  pure function of ``(scene.seed, frame)``.
- **Visibility.** Joint ``j`` of person ``p`` is visible when it projects inside the image (``z > 0``, finite)
  and the z-buffer depth at its pixel is not nearer than the joint's *own surface depth* by more than
  ``visibility_tol_m`` (0.05 m): the own surface depth is where the exact ray through the joint enters
  the nearest of the person's capsules that contain the joint (its bones, the torso, the head). So
  people occlude each other, and a body part in front of the own body hides a joint too (as Panoptic's
  visibility does).

Hand-written: no library renders stick-figure people into depth / thermal images with a person-id
buffer; the geometry is a few closed-form pieces reused from :mod:`hriml.sensing.depth`.

Frames: ``Scene.poses`` are ``world`` (z up, metres); ``render`` returns ``joints_3d`` in the ``camera`` frame
(OpenCV convention, x right, y down, z forward) and ``joints_2d`` in pixels of the rendered size.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from hriml.data.gestures import t_pose
from hriml.data.synthetic import SPEEDS, generate_sequence, make_subjects
from hriml.sensing.depth import DEFAULT_RADII, _plan, body_capsules  # _plan: the capsules in body_capsules order
from hriml.sensing.frames import RigidTransform
from hriml.sensing.pinhole import Intrinsics
from hriml.skeleton import PANOPTIC15, convert_layout

__all__ = [
    "IMAGE_SIZE",
    "HFOV_DEG",
    "WALL_Y_M",
    "MIN_PELVIS_GAP_M",
    "DEPTH_RANGE_M",
    "OCCLUSION_BINS",
    "SceneCamera",
    "Scene",
    "make_scene_sequence",
    "scene_capsules",
    "render",
    "occlusion_level",
    "occlusion_summary",
]

#: (width, height) of the seed's network input (§5.1.2)
IMAGE_SIZE: tuple[int, int] = (455, 256)
#: horizontal field of view of the default camera (degrees; assumption, see the module docstring)
HFOV_DEG = 90.0
#: the back wall's world y (m)
WALL_Y_M = 8.0
#: the least floor distance between two people's pelvises, in every frame (m)
MIN_PELVIS_GAP_M = 0.6
#: camera-frame depth range of each pelvis, in every frame (m)
DEPTH_RANGE_M: tuple[float, float] = (2.0, 6.0)
#: occlusion levels (share of a person's joints hidden): name -> (low, high], "none" is exactly 0
OCCLUSION_BINS: dict[str, tuple[float, float]] = {
    "none": (-1.0, 0.0),
    "light": (0.0, 1.0 / 3.0),
    "moderate": (1.0 / 3.0, 2.0 / 3.0),
    "heavy": (2.0 / 3.0, 1.0),
}

_PELVIS = PANOPTIC15.index("pelvis")
_NOSE = PANOPTIC15.index("nose")
_J = PANOPTIC15.n_joints

# thermal-like intensity per capsule segment
_SEGMENT_WARMTH = {
    "head": 1.05, "neck": 1.05, "torso": 1.0, "abdomen": 1.0, "chest": 1.0, "pelvis": 1.0, "shoulder": 1.0,
    "upper_arm": 0.95, "thigh": 0.95, "forearm": 0.9, "shank": 0.9, "other": 0.95,
}  # fmt: skip
_BG_WALL, _BG_FLOOR = 0.2, 0.23


def _segments() -> list[str]:
    """Segment name per capsule of :func:`scene_capsules` (bones, torso, then the head sphere)."""
    return [seg for _, seg, _, _ in _plan(PANOPTIC15)] + ["head"]


# ----------------------------------------------------------------------------------------- camera
@dataclass(frozen=True)
class SceneCamera:
    """One camera of a scene: ``intrinsics`` and ``camera_to_world`` (``RigidTransform`` camera -> world)."""

    intrinsics: Intrinsics
    camera_to_world: RigidTransform

    def __post_init__(self) -> None:
        T = self.camera_to_world
        if T.src != "camera" or T.dst != "world":
            raise ValueError(
                f"SceneCamera.camera_to_world: expected a camera -> world transform, got {T.src} -> {T.dst}"
            )

    @classmethod
    def default(
        cls,
        image_size: tuple[int, int] = IMAGE_SIZE,
        hfov_deg: float = HFOV_DEG,
        eye=(0.0, 0.0, 1.3),
        target=(0.0, 4.0, 0.9),
    ) -> SceneCamera:
        """The default camera: ``image_size`` = (width, height), ``hfov_deg`` horizontal FOV, square pixels."""
        w, h = image_size
        return cls(Intrinsics.from_fov(w, h, hfov_deg), RigidTransform.look_at(eye, target))

    @property
    def world_to_camera(self) -> RigidTransform:
        return self.camera_to_world.inverse()

    @property
    def image_size(self) -> tuple[int, int]:
        return self.intrinsics.width, self.intrinsics.height

    def resized(self, image_size: tuple[int, int]) -> SceneCamera:
        """The same camera at another image size (same fields of view: ``f`` and ``c`` scaled per axis)."""
        w, h = (int(v) for v in image_size)
        K = self.intrinsics
        if (w, h) == (K.width, K.height):
            return self
        sx, sy = w / K.width, h / K.height
        # pixel centres at integers: the image spans [-0.5, W - 0.5), so c + 0.5 scales with the size
        intr = Intrinsics(K.fx * sx, K.fy * sy, (K.cx + 0.5) * sx - 0.5, (K.cy + 0.5) * sy - 0.5, w, h)
        return replace(self, intrinsics=intr)


# ------------------------------------------------------------------------------------------ scene
@dataclass
class Scene:
    """People of one scene: ``poses (T, P, 15, 3)`` float32, ``PANOPTIC15``, metres, ``world`` frame (z up).

    ``camera`` sees them; ``fps`` the frame rate; ``seed`` seeds the render noise; ``wall_y`` is the back
    wall's world y (m); ``subjects`` the subject id per person; ``meta`` placement details.
    """

    poses: np.ndarray
    camera: SceneCamera = field(default_factory=SceneCamera.default)
    fps: float = 10.0
    seed: int = 0
    wall_y: float = WALL_Y_M
    subjects: list[str] = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        P = np.asarray(self.poses, dtype=np.float32)
        if P.ndim != 4 or P.shape[2:] != (_J, 3) or P.shape[0] < 1:
            raise ValueError(f"Scene.poses: expected shape (T, P, {_J}, 3) in PANOPTIC15, got {P.shape}")
        self.poses = P
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"Scene.fps: expected a positive number, got {self.fps!r}")
        if not self.subjects:
            self.subjects = [f"P{i}" for i in range(P.shape[1])]

    @property
    def n_frames(self) -> int:
        return self.poses.shape[0]

    @property
    def n_people(self) -> int:
        return self.poses.shape[1]

    def poses_camera(self) -> np.ndarray:
        """``(T, P, 15, 3)`` in the camera frame (float32)."""
        return self.camera.world_to_camera.apply(self.poses).astype(np.float32)


def make_scene_sequence(
    n_people: int,
    duration_s: float,
    fps: float = 10.0,
    seed: int = 0,
    camera: SceneCamera | None = None,
    max_tries: int = 2000,
    t_pose_share: float = 0.0,
) -> Scene:
    """A scene of ``n_people`` (1-4) different synthetic subjects for ``duration_s`` seconds at ``fps``.

    Placement rules in the module docstring (pelvis 2-6 m deep and in view in every frame, pelvises at
    least 0.6 m apart). ``t_pose_share``: the chance that a person holds the operators' registration T-pose
    (:func:`hriml.data.gestures.t_pose`, seed §3.4) over a random window of 40-70 % of the scene (the
    bench-work generator itself never raises its arms sideways); ``meta["t_pose"]`` gives each person's
    ``(start, end)`` frame or ``None``. A pure function of its arguments. Raises ``ValueError`` when
    ``max_tries`` placements of a person all fail.
    """
    if not (isinstance(n_people, (int, np.integer)) and 1 <= n_people <= 4):
        raise ValueError(f"make_scene_sequence: n_people must be an int in 1..4, got {n_people!r}")
    if not 0.0 <= t_pose_share <= 1.0:
        raise ValueError(f"make_scene_sequence: t_pose_share must be in [0, 1], got {t_pose_share!r}")
    if not (duration_s > 0 and fps > 0):
        raise ValueError(f"make_scene_sequence: duration_s and fps must be positive, got {duration_s}, {fps}")
    camera = SceneCamera.default() if camera is None else camera
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5CE7E]))
    subjects = make_subjects(16, seed=seed)
    chosen = rng.choice(len(subjects), size=n_people, replace=False)
    w2c = camera.world_to_camera
    K = camera.intrinsics
    mu, mv = 0.05 * K.width, 0.05 * K.height
    placed: list[np.ndarray] = []  # world poses (T, 15, 3)
    meta = {"yaw": [], "origin": [], "speed": [], "t_pose": []}
    # the T-pose draws come from their own stream, so t_pose_share = 0 leaves every other draw as it was
    rng_t = np.random.default_rng(np.random.SeedSequence([seed, 0x7B05E]))
    for i in chosen:
        speed = str(rng.choice(SPEEDS))
        seq = generate_sequence(subjects[i], rng, speed=speed, duration_s=duration_s, fps=fps)
        inh = np.asarray(seq.poses, dtype=np.float64)
        window = None
        if t_pose_share > 0 and rng_t.random() < t_pose_share:
            T = len(inh)
            n = max(1, int(round(rng_t.uniform(0.4, 0.7) * T)))
            a = int(rng_t.integers(0, T - n + 1))
            window = (a, a + n)
            inh = inh.copy()
            for k in range(a, a + n):
                inh[k] = t_pose(inh[k], subjects[i])
        meta["t_pose"].append(window)
        local = convert_layout(inh, "INHARD17", "PANOPTIC15").astype(np.float64)
        centre = np.nanmean(local[:, _PELVIS, :2], axis=0)
        local[..., :2] -= centre
        for _ in range(max_tries):
            yaw = rng.uniform(-np.pi, np.pi)
            c, s = np.cos(yaw), np.sin(yaw)
            Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            origin = np.array([rng.uniform(-5.0, 5.0), rng.uniform(1.0, WALL_Y_M - 1.0), 0.0])
            world = local @ Rz.T + origin
            pel = w2c.apply(world[:, _PELVIS])
            uv, z = K.project(pel)
            with np.errstate(invalid="ignore"):
                ok = (z >= DEPTH_RANGE_M[0]).all() and (z <= DEPTH_RANGE_M[1]).all()
                ok = ok and ((uv[:, 0] >= mu) & (uv[:, 0] <= K.width - 1 - mu)).all()
                ok = ok and ((uv[:, 1] >= mv) & (uv[:, 1] <= K.height - 1 - mv)).all()
                ok = ok and world[..., 1].max() < WALL_Y_M - 0.3
            if ok and placed:
                gaps = [np.linalg.norm(world[:, _PELVIS, :2] - o[:, _PELVIS, :2], axis=-1).min() for o in placed]
                ok = min(gaps) >= MIN_PELVIS_GAP_M
            if ok:
                break
        else:
            raise ValueError(
                f"make_scene_sequence: could not place person {len(placed) + 1} of {n_people} in {max_tries} tries "
                f"(pelvis {DEPTH_RANGE_M} m deep, in view, >= {MIN_PELVIS_GAP_M} m apart); try another seed"
            )
        placed.append(world)
        meta["yaw"].append(float(yaw))
        meta["origin"].append(origin)
        meta["speed"].append(speed)
    poses = np.stack(placed, axis=1).astype(np.float32)
    return Scene(poses, camera, fps=float(fps), seed=int(seed), subjects=[subjects[i].id for i in chosen], meta=meta)


# ----------------------------------------------------------------------------------------- render
@lru_cache(maxsize=8)
def _pixel_rays(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Unit ray directions ``(H, W, 3)`` through the pixel centres (camera frame) and ``|(x, y, 1)|`` ``(H, W)``."""
    u = np.arange(intr.width, dtype=np.float64)
    v = np.arange(intr.height, dtype=np.float64)
    uu, vv = np.meshgrid(u, v)
    d = np.stack([(uu - intr.cx) / intr.fx, (vv - intr.cy) / intr.fy, np.ones_like(uu)], axis=-1)
    norm = np.linalg.norm(d, axis=-1)
    d = d / norm[..., None]
    d.setflags(write=False)
    norm.setflags(write=False)
    return d, norm


def scene_capsules(poses_world, radii: dict[str, float] | None = None):
    """Capsules of people ``(P, 15, 3)`` (world): ``a, b (P, K, 3)``, ``r (K,)``, world frame.

    :func:`body_capsules` of ``PANOPTIC15`` (bones, torso) plus a head sphere on ``nose`` (last capsule).
    """
    P = np.asarray(poses_world, dtype=np.float64)
    a, b, r = body_capsules(P, PANOPTIC15, radii)
    head = P[:, _NOSE][:, None, :]
    rh = float((radii or {}).get("head", DEFAULT_RADII["head"]))
    return np.concatenate([a, head], axis=1), np.concatenate([b, head], axis=1), np.append(r, rh)


def _ray_capsule_t(d: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """Distance along unit rays ``d (M, 3)`` from the origin to one capsule ``a, b (3,)``, ``r``; inf on a miss.

    Same closed form as :func:`hriml.sensing.depth.ray_capsule_hits` (cylinder's smaller root within the
    axis, and the two caps' near roots; only ``t > 0``), for one capsule and many rays, without the frame axis.
    """
    r2 = r * r

    def sphere(c):
        B = -(d @ c)  # d . (o - c), o = 0
        disc = B * B - (c @ c - r2)
        with np.errstate(invalid="ignore"):
            t = -B - np.sqrt(disc)
        return np.where((disc >= 0) & (t > 0), t, np.inf)

    best = sphere(a)
    ba = b - a
    L = float(np.linalg.norm(ba))
    if L < 1e-12:
        return best
    best = np.minimum(best, sphere(b))
    w = ba / L
    oa = -a
    dw = d @ w
    ow = float(oa @ w)
    op = oa - ow * w
    # |dp|^2 = 1 - dw^2, dp . op = d . op (op is perpendicular to w), |op|^2 - r^2
    A = 1.0 - dw * dw
    Bh = d @ op
    C = float(op @ op) - r2
    disc = Bh * Bh - A * C
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-Bh - np.sqrt(disc)) / A
        y = ow + t * dw
        ok = (A > 1e-15) & (disc >= 0) & (t > 0) & (y >= 0) & (y <= L)
    return np.minimum(best, np.where(ok, t, np.inf))


def _bbox(intr: Intrinsics, a: np.ndarray, b: np.ndarray, r: float) -> tuple[int, int, int, int] | None:
    """Pixel rectangle ``(u0, u1, v0, v1)`` (end exclusive) bounding a camera-frame capsule's image; None if empty."""
    lo = np.minimum(a, b) - r
    hi = np.maximum(a, b) + r
    if hi[2] <= 1e-6:
        return None  # behind the camera
    if lo[2] <= 1e-3:
        return 0, intr.width, 0, intr.height  # straddles the camera plane: test every pixel
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    uv, _ = intr.project(corners)
    u0 = max(int(np.floor(uv[:, 0].min())), 0)
    u1 = min(int(np.ceil(uv[:, 0].max())) + 1, intr.width)
    v0 = max(int(np.floor(uv[:, 1].min())), 0)
    v1 = min(int(np.ceil(uv[:, 1].max())) + 1, intr.height)
    if u0 >= u1 or v0 >= v1:
        return None
    return u0, u1, v0, v1


def _plane_t(d: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    dn = d @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = float(point @ normal) / dn
    return np.where((np.abs(dn) > 1e-12) & (t > 0), t, np.inf)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances ``(..., K)`` from points ``p (..., 1, 3)`` to segments ``a, b (..., K, 3)``."""
    ba = b - a
    L2 = np.sum(ba * ba, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.clip(np.where(L2 > 1e-24, np.sum((p - a) * ba, axis=-1) / L2, 0.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[..., None] * ba), axis=-1)


def render(
    scene: Scene,
    frame: int,
    image_size: tuple[int, int] | None = None,
    visibility_tol_m: float = 0.05,
    noise: bool = True,
    radii: dict[str, float] | None = None,
) -> dict[str, np.ndarray]:
    """Render frame ``frame`` of ``scene`` (at ``image_size`` = (width, height); ``None``: the camera's own).

    Returns a dict of NumPy arrays:

    - ``depth (H, W)`` float32: metres along the optical axis; finite > 0 everywhere (floor / back wall behind
      the people), no holes, no noise;
    - ``thermal (H, W)`` float32: thermal-like intensity (body ~1.0, background ~0.2; ``noise=False``: no noise);
    - ``person_id (H, W)`` int16: index of the person seen at the pixel, -1 for background;
    - ``joints_2d (P, 15, 2)`` float32 pixels (``Intrinsics.project`` of ``joints_3d``; NaN behind the camera);
    - ``joints_3d (P, 15, 3)`` float32, camera frame, metres;
    - ``visible (P, 15)`` bool (rules in the module docstring).
    """
    if not (0 <= int(frame) < scene.n_frames):
        raise ValueError(f"render: frame must be in [0, {scene.n_frames}), got {frame!r}")
    if not visibility_tol_m >= 0:
        raise ValueError(f"render: visibility_tol_m must be >= 0, got {visibility_tol_m!r}")
    frame = int(frame)
    cam = scene.camera if image_size is None else scene.camera.resized(image_size)
    intr = cam.intrinsics
    H, W = intr.height, intr.width
    w2c = cam.world_to_camera
    dirs, norm = _pixel_rays(intr)

    # room: back wall (world y = wall_y, normal -y) and floor (z = 0, normal +z), in the camera frame
    wall_p = w2c.apply(np.array([0.0, scene.wall_y, 0.0]))
    wall_n = w2c.apply_vectors(np.array([0.0, -1.0, 0.0]))
    floor_p = w2c.apply(np.zeros(3))
    floor_n = w2c.apply_vectors(np.array([0.0, 0.0, 1.0]))
    t_wall = _plane_t(dirs, wall_p, wall_n)
    t_floor = _plane_t(dirs, floor_p, floor_n)
    on_floor = t_floor < t_wall
    zbuf = np.minimum(t_wall, t_floor) / norm  # (H, W) depth along the optical axis
    if not np.isfinite(zbuf).all():
        raise ValueError(
            "render: some pixels see neither the floor nor the back wall; the camera must look towards +y "
            f"(the wall at world y = {scene.wall_y}) from in front of it"
        )
    pid = np.full((H, W), -1, dtype=np.int16)
    cap = np.full((H, W), -1, dtype=np.int16)

    world = scene.poses[frame].astype(np.float64)  # (P, 15, 3)
    a_w, b_w, r = scene_capsules(world, radii)
    a = w2c.apply(a_w)
    b = w2c.apply(b_w)
    P, K = a.shape[:2]
    for p in range(P):
        for k in range(K):
            if not (np.isfinite(a[p, k]).all() and np.isfinite(b[p, k]).all()):
                continue
            box = _bbox(intr, a[p, k], b[p, k], float(r[k]))
            if box is None:
                continue
            u0, u1, v0, v1 = box
            d = dirs[v0:v1, u0:u1].reshape(-1, 3)
            z = (_ray_capsule_t(d, a[p, k], b[p, k], float(r[k])) / norm[v0:v1, u0:u1].reshape(-1)).reshape(
                v1 - v0, u1 - u0
            )
            zb = zbuf[v0:v1, u0:u1]
            nearer = z < zb
            if nearer.any():
                zb[nearer] = z[nearer]
                pid[v0:v1, u0:u1][nearer] = p
                cap[v0:v1, u0:u1][nearer] = k

    # thermal-like intensity
    segs = _segments()
    warmth = np.array([_SEGMENT_WARMTH.get(s, 0.95) for s in segs] + [0.0])  # index -1 -> 0.0 (unused)
    body = cap >= 0
    thermal = np.where(on_floor, _BG_FLOOR, _BG_WALL)
    thermal = np.where(body, warmth[cap] - 0.015 * np.maximum(zbuf - 2.0, 0.0), thermal)
    if noise:
        g = np.random.default_rng(np.random.SeedSequence([scene.seed, frame, 0x7E])).standard_normal((H, W))
        thermal = thermal + g * np.where(body, 0.02, 0.03)

    # joints and visibility
    j3 = w2c.apply(world)  # (P, 15, 3)
    uv, zj = intr.project(j3)
    finite = np.isfinite(j3).all(axis=-1)
    inside = intr.in_image(uv) & finite & (zj > 0)
    # own surface depth: the exact ray through each joint against the person's capsules containing it
    dist = _point_segment_distance(j3[:, :, None, :], a[:, None], b[:, None])  # (P, 15, K)
    with np.errstate(invalid="ignore"):
        contains = dist <= r + 1e-6
    own = np.full((P, _J), np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        rays = j3 / np.linalg.norm(j3, axis=-1, keepdims=True)
    for p in range(P):
        for k in range(K):
            js = np.flatnonzero(contains[p, :, k] & inside[p])
            if js.size:
                t = _ray_capsule_t(rays[p, js], a[p, k], b[p, k], float(r[k]))
                own[p, js] = np.minimum(own[p, js], t * rays[p, js, 2])  # depth along the optical axis
    own = np.where(np.isfinite(own), own, zj)  # a joint no capsule contains (NaN bones): its own depth
    px = np.floor(np.where(inside[..., None], uv, 0.0) + 0.5).astype(np.int64)
    zpix = zbuf[np.clip(px[..., 1], 0, H - 1), np.clip(px[..., 0], 0, W - 1)]
    visible = inside & (zpix >= own - visibility_tol_m)

    return {
        "depth": zbuf.astype(np.float32),
        "thermal": thermal.astype(np.float32),
        "person_id": pid,
        "joints_2d": uv.astype(np.float32),
        "joints_3d": j3.astype(np.float32),
        "visible": visible,
    }


# -------------------------------------------------------------------------------------- occlusion
def occlusion_level(visible) -> np.ndarray:
    """Share of each person's joints that are hidden: ``visible (..., P, J)`` bool -> ``(..., P)`` in [0, 1]."""
    v = np.asarray(visible)
    if v.ndim < 2 or v.dtype != np.bool_:
        raise ValueError(f"occlusion_level: visible expected a bool array (..., P, J), got {v.dtype} {v.shape}")
    return 1.0 - v.mean(axis=-1)


def occlusion_summary(visible) -> dict:
    """Scene-level summary of ``visible (..., P, J)`` (one frame or many).

    ``hidden_share`` (share of all joints hidden), ``mean_level`` / ``max_level`` (over people-frames of
    :func:`occlusion_level`), ``n_person_frames``, and ``bins``: people-frames per ``OCCLUSION_BINS`` level
    (``none`` = no joint hidden, then (0, 1/3], (1/3, 2/3], (2/3, 1]).
    """
    lev = occlusion_level(visible).reshape(-1)
    v = np.asarray(visible)
    bins = {name: int(((lev > lo) & (lev <= hi)).sum()) for name, (lo, hi) in OCCLUSION_BINS.items()}
    return {
        "hidden_share": float(1.0 - v.mean()) if v.size else 0.0,
        "mean_level": float(lev.mean()) if lev.size else 0.0,
        "max_level": float(lev.max()) if lev.size else 0.0,
        "n_person_frames": int(lev.size),
        "bins": bins,
    }
