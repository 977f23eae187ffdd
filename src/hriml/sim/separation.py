"""Safety you can read: per control step, the separation between the people's bodies and the robot's links, the
ISO/TS 15066 protective separation distance, contacts, and the robot's speed near a person.

:class:`SafetyMonitor` is fed the *true* poses (not the perceived ones) and the robot's joint angles every control
step. Definitions (the metrics of :meth:`SafetyMonitor.metrics`):

- ``sep_min_m``: the minimum over the trial of the **separation**: the smallest distance between any body capsule
  of a guarded person (:func:`hriml.sensing.depth.body_capsules`, INHARD17: the bones and the head; not its
  vertical torso capsule, which ignores the trunk's lean: the spine bones' capsules cover the trunk) and any robot
  capsule (:func:`hriml.robot.collision.ur5_link_capsules`: base to tool), surface to surface (m; <= 0 is contact).
- ``contacts``: the number of contact onsets (separation falling to <= 0); ``contact_s``: the time in contact;
  ``contact_pairs``: at each onset, which robot capsule met which body capsule, counted (``"forearm/spine-chest:3;
  wrist1/spine-chest:1"``, most frequent first; empty without contacts).
- ``psd_s``: time during which the separation is below the ISO/TS 15066:2016 §5.5.4.2.3 protective separation
  distance ``S_p`` (:class:`hriml.sim.zones.SpeedSeparationZone`, defaults: T_r = 0.1 s, T_s = 0.3 s, Z_d =
  0.05 m, Z_r = 0.01 m) with the standard's default human speed v_h = 1.6 m/s; ``psd_measured_s``: the same with
  v_h the measured approach speed of the person's closest point toward the robot. In both, v_r is the speed of
  the robot's closest point toward the person (>= 0).
- ``v_near_max_mps``: the largest speed of any robot point (the capsules' end points: on a rigid link the
  displacement is affine along the segment, so its largest value is at an end) while a guarded person is within
  ``near_m`` of the robot (0 when nobody came that close); ``near_s``: the time a person was that close.
- ``v_max_mps``: the largest robot point speed over the whole trial.

Speeds are finite differences over one control step ``dt``. A *guarded* person is one the robot must not touch
(the caller decides: every person in a safety trial; in a collaboration everyone but an operator exchanging an
object with the robot). Hand-written: bookkeeping around the capsule distances.
"""

from __future__ import annotations

import math

import numpy as np

from hriml.checks import finite_number
from hriml.robot.collision import LINK_NAMES, segment_distance, ur5_link_capsules
from hriml.sensing.depth import body_capsules, capsule_names
from hriml.sim.zones import SpeedSeparationZone

__all__ = ["SafetyMonitor", "SAFETY_KEYS", "pairs_text", "parse_pairs", "separation"]

SAFETY_KEYS = ("sep_min_m", "contacts", "contact_s", "contact_pairs", "psd_s", "psd_measured_s", "near_s",
               "v_near_max_mps", "v_max_mps")


def separation(body_a, body_b, body_r, robot_a, robot_b, robot_r) -> tuple[float, int, int, float, float]:
    """The smallest capsule separation between body capsules ``(K, 3), (K, 3), (K,)`` and robot capsules
    ``(L, 3), (L, 3), (L,)``: ``(separation m, body capsule k, robot capsule l, s on k, t on l)``."""
    d, s, t = segment_distance(body_a[:, None], body_b[:, None], robot_a[None], robot_b[None])
    gap = d - body_r[:, None] - robot_r[None]
    gap = np.where(np.isfinite(gap), gap, np.inf)  # a missing joint's capsule is nowhere
    k, m = np.unravel_index(int(np.argmin(gap)), gap.shape)
    return float(gap[k, m]), int(k), int(m), float(s[k, m]), float(t[k, m])


def pairs_text(pairs: dict[str, int]) -> str:
    """``{"forearm/spine-chest": 3, ...}`` as ``"forearm/spine-chest:3;..."``, most frequent first (ties by name)."""
    return ";".join(f"{k}:{v}" for k, v in sorted(pairs.items(), key=lambda kv: (-kv[1], kv[0])))


def parse_pairs(text) -> dict[str, int]:
    """The inverse of :func:`pairs_text` (empty, None or NaN: no pairs)."""
    if not isinstance(text, str) or not text:
        return {}
    return {k: int(v) for k, v in (item.rsplit(":", 1) for item in text.split(";"))}


class SafetyMonitor:
    """The per-step safety bookkeeping of the module docstring; ``update`` once per control step, then ``metrics``."""

    def __init__(self, dt: float, near_m: float = 0.30, zone: SpeedSeparationZone | None = None,
                 zone_measured: SpeedSeparationZone | None = None, layout: str = "INHARD17"):
        self.dt = finite_number("SafetyMonitor: dt", dt, 0.0, strict=True)
        self.near_m = finite_number("SafetyMonitor: near_m", near_m, 0.0)
        self.zone = zone or SpeedSeparationZone()
        self.zone_measured = zone_measured or SpeedSeparationZone(v_h="measured")
        self.layout = layout
        # the depth renderer's vertical torso ignores the trunk's lean: the spine bones' capsules cover the trunk
        self._body = np.array([n != "torso" for n in capsule_names(layout)])
        self._body_names = [n for n in capsule_names(layout) if n != "torso"]
        self.pairs: dict[str, int] = {}  # "robot capsule/body capsule" -> contact onsets
        self._robot_prev = self._body_prev = None
        self.sep_min = math.inf
        self.contacts, self.contact_steps, self.psd_steps, self.psd_meas_steps, self.near_steps = 0, 0, 0, 0, 0
        self.v_near_max = self.v_max = 0.0
        self._in_contact = False
        self.last_separation = math.inf

    def update(self, poses, guarded, q) -> float:
        """One control step: true poses ``(P, J, 3)`` (``robot_base``), ``guarded (P,)`` bool, joint angles ``q``;
        the step's separation (inf when nobody is guarded)."""
        ra, rb, rr = ur5_link_capsules(q)
        P = np.asarray(poses, dtype=np.float64)
        ba, bb, br = body_capsules(P, self.layout)  # (P, K, 3), (P, K, 3), (K,)
        ba, bb, br = ba[:, self._body], bb[:, self._body], br[self._body]
        disp_a, disp_b = (ra - self._robot_prev[0], rb - self._robot_prev[1]) if self._robot_prev else (0 * ra, 0 * rb)
        speed = max(np.linalg.norm(disp_a, axis=1).max(), np.linalg.norm(disp_b, axis=1).max()) / self.dt
        self.v_max = max(self.v_max, float(speed))
        g = np.asarray(guarded, dtype=bool)
        sep = math.inf
        if g.any():
            K = ba.shape[1]
            sep, k, m, s, t = separation(ba[g].reshape(-1, 3), bb[g].reshape(-1, 3), np.tile(br, int(g.sum())),
                                         ra, rb, rr)
            if math.isfinite(sep):
                person, cap = np.flatnonzero(g)[k // K], k % K
                if sep <= 0.0 and not self._in_contact:
                    pair = f"{LINK_NAMES[m]}/{self._body_names[cap]}"
                    self.pairs[pair] = self.pairs.get(pair, 0) + 1
                self._count(sep, speed, *self._approach(ba, bb, person, cap, s, ra, rb, m, t, disp_a, disp_b))
        self._robot_prev, self._body_prev = (ra, rb), (ba, bb)
        self.last_separation = sep
        return sep

    def _approach(self, ba, bb, person, cap, s, ra, rb, m, t, disp_a, disp_b) -> tuple[float, float]:
        """``(v_h, v_r)``: the approach speeds (>= 0, m/s) of the closest human point toward the robot and of the
        closest robot point toward the person."""
        hp = ba[person, cap] + s * (bb[person, cap] - ba[person, cap])
        rp = ra[m] + t * (rb[m] - ra[m])
        gap = hp - rp
        n = gap / max(float(np.linalg.norm(gap)), 1e-9)  # robot -> person
        v_r = float(((disp_a[m] + t * (disp_b[m] - disp_a[m])) / self.dt) @ n)
        v_h = 0.0
        if self._body_prev is not None and self._body_prev[0].shape == ba.shape:
            pa, pb = self._body_prev[0][person, cap], self._body_prev[1][person, cap]
            hp_prev = pa + s * (pb - pa)
            if np.isfinite(hp_prev).all():
                v_h = float(-((hp - hp_prev) / self.dt) @ n)
        return max(v_h, 0.0), max(v_r, 0.0)

    def _count(self, sep: float, speed: float, v_h: float, v_r: float) -> None:
        self.sep_min = min(self.sep_min, sep)
        contact = sep <= 0.0
        self.contacts += int(contact and not self._in_contact)
        self.contact_steps += int(contact)
        self._in_contact = contact
        self.psd_steps += int(sep < self.zone.protective_distance(0.0, v_r))  # S_p with v_h = 1.6 m/s
        self.psd_meas_steps += int(sep < self.zone_measured.protective_distance(v_h, v_r))
        if sep < self.near_m:
            self.near_steps += 1
            self.v_near_max = max(self.v_near_max, speed)

    def metrics(self) -> dict:
        """The trial's safety metrics (module docstring); ``sep_min_m`` is None when nobody was ever guarded."""
        dt = self.dt
        return {"sep_min_m": self.sep_min if math.isfinite(self.sep_min) else None, "contacts": self.contacts,
                "contact_s": self.contact_steps * dt, "contact_pairs": pairs_text(self.pairs),
                "psd_s": self.psd_steps * dt,
                "psd_measured_s": self.psd_meas_steps * dt, "near_s": self.near_steps * dt,
                "v_near_max_mps": self.v_near_max, "v_max_mps": self.v_max}
