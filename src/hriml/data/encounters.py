"""Pass-by encounters of real people (ETH / UCY): extraction, geometric side and timing labels, QTC_C chains and
the sign-vote rule baseline (seed 003 §II-C, §III on real motion).

**The encounter rule** (:func:`extract_encounters`). Trajectories are on one time grid (``k / rate_hz``,
:meth:`hriml.data.eth_ucy.PedestrianRecording.resampled`). For every two people, over each run of grid times
at which both are present without a break, the distance ``d(t)`` between them is taken. An encounter is a local
minimum of ``d`` at a time ``t_c`` strictly inside the run (the *closest point*) with

1. ``d(t_c) <= max_distance_m`` (2 m);
2. *approach* and *separation*: within ``window_s`` (5 s) before ``t_c``, ``d`` rises to at least
   ``d(t_c) + approach_m`` (1 m) before it falls below ``d(t_c)`` again, and likewise after ``t_c`` (the
   minimum's topographic prominence within the window, :func:`scipy.signal.find_peaks` on ``-d``);

so a pair that meets twice gives two encounters, and two people who walk side by side give none. The
encounter keeps the grid samples within ``window_s`` of ``t_c`` (inside the run); k is the person of the lower
id, l the other.

**Direction** (at ``t_c``, from the two velocities): ``"standing"`` if either speed is below ``min_speed``
(0.2 m/s), else ``"opposite"`` if the angle between the headings is above 120 deg, ``"same"`` below 60 deg,
``"crossing"`` in between.

**Side** (the convention of :func:`hriml.data.pedestrians.make_passby` and seed 003's Fig. 8): the side to which
k passes l, seen along k's motion relative to l: ``"left"`` when the relative motion turns counter-clockwise,
``(v_l - v_k) x (p_l - p_k) > 0`` at ``t_c``, i.e. l passes on k's right as when both step to their own left;
QTC_C's side symbols c and d are then ``-``. ``"right"`` for ``< 0``; ``"none"`` for 0. For a head-on pass
(angle above 90 deg) this is the side by each person's own heading, the same for both.

**Timing**: the *predicted miss distance* ``m(t) = (v_l - v_k) x (p_l - p_k) / |v_l - v_k|`` is the distance
at which the two would pass if both kept their current velocities, signed ``+`` on the encounter's side; at
``t_c`` it is ``d(t_c)``. The circumvention's onset is the last window time at or before ``t_c`` when
``m <= ONSET_FRACTION * d(t_c)`` (0.2: still on, or near, a collision course), its lead ``t_c - onset``.
The timing is the nearest lead of :data:`hriml.data.pedestrians.ONSET_LEAD_S` (``"early"`` 2.5, ``"mid"`` 2.0,
``"late"`` 1.5 s, so boundaries at 2.25 and 1.75 s); ``"none"`` (lead NaN) when ``m`` stays above the threshold
all through the window (they were already going to pass apart). On the generator's head-on pass-bys sampled at
2.5 Hz and resampled like the real ones, this 20 % rise comes on average 0.01-0.08 s after the generator's
onset (at most 0.25 s off), and the timing class is the generator's in 180 of 180 trials (30 per condition).

**Chains** (:func:`encounter_chain`): QTC_C of k and l (:func:`hriml.qsr.qtc.qtc_states`) on the encounter's
window, from the annotated trajectories (an upper bound) or from tracked ones that the caller has matched to the
two people. **Rule baseline** (:func:`side_vote`): the sign of the sum of both side symbols over the chain's
states stamped at or before ``t_c``. :meth:`Encounter.to_passby` gives the :class:`~hriml.data.pedestrians.PassBy`
that the QTC HMM task consumes (``labels``: side, timing, kind ``"human_human"``, class ``"<side>_<timing>"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import find_peaks

from hriml.checks import finite_number
from hriml.data.eth_ucy import DEFAULT_MAX_GAP_S, Trajectory, in_gaps, read_eth_ucy
from hriml.data.pedestrians import ONSET_LEAD_S, PassBy
from hriml.qsr.qtc import QTCChain, qtc_states

__all__ = ["DIRECTIONS", "ONSET_FRACTION", "Encounter", "extract_encounters", "read_encounters", "passing_side",
           "miss_distance", "circumvention_lead", "timing_of", "encounter_chain", "side_vote"]

DIRECTIONS = ("opposite", "same", "crossing", "standing")
OPPOSITE_ABOVE_DEG, SAME_BELOW_DEG = 120.0, 60.0  # angle between the headings at the closest point
ONSET_FRACTION = 0.2
_ON_GRID_TOL = 1e-6  # a trajectory's times must be whole multiples of 1 / rate_hz within this many periods


@dataclass(frozen=True)
class Encounter:
    """Two people passing each other (module docstring), in the scene's ``world`` frame.

    ``t``: ``(T,)`` grid times of the window (s); ``k``, ``l``: ``(T, 2)`` positions (m); ``velocity_k``,
    ``velocity_l``: ``(T, 2)`` m/s; ``t_closest``, ``min_distance``: the closest point; ``angle_deg``: between
    the two headings at ``t_closest`` (NaN when someone stands); ``lead_s``: the circumvention's lead (NaN
    for timing ``"none"``).
    """

    scene: str
    person_k: int
    person_l: int
    t: np.ndarray
    k: np.ndarray
    l: np.ndarray  # noqa: E741 -- the QTC literature's name for the second agent
    velocity_k: np.ndarray
    velocity_l: np.ndarray
    t_closest: float
    min_distance: float
    direction: str
    angle_deg: float
    side: str
    timing: str
    lead_s: float
    rate_hz: float
    params: dict = field(default_factory=dict)

    @property
    def labels(self) -> dict:
        """Side, timing, kind and class, as :class:`~hriml.data.pedestrians.PassBy` labels them."""
        return {"side": self.side, "timing": self.timing, "kind": "human_human",
                "class": f"{self.side}_{self.timing}"}

    def to_passby(self) -> PassBy:
        """This encounter as the pass-by record the QTC HMM task reads (both onsets: ``t_closest - lead_s``)."""
        onset = self.t_closest - self.lead_s
        params = {"scene": self.scene, "person_k": self.person_k, "person_l": self.person_l,
                  "direction": self.direction, "angle_deg": self.angle_deg, "min_distance_m": self.min_distance,
                  "lead_s": self.lead_s, **self.params}
        return PassBy(t=self.t, k=self.k, l=self.l, robot_pose=None, labels=self.labels, t_closest=self.t_closest,
                      onset_k=onset, onset_l=onset, fps=self.rate_hz, params=params)


# ---------------------------------------------------------------------------------------------------------
# Geometric labels
# ---------------------------------------------------------------------------------------------------------


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def passing_side(k, l, velocity_k, velocity_l) -> str:  # noqa: E741
    """``"left"`` / ``"right"`` / ``"none"``: the sign of ``(v_l - v_k) x (p_l - p_k)`` (module docstring)."""
    s = float(_cross(np.asarray(velocity_l, float) - np.asarray(velocity_k, float),
                     np.asarray(l, float) - np.asarray(k, float)))
    return "left" if s > 0 else "right" if s < 0 else "none"


def miss_distance(k, l, velocity_k, velocity_l) -> np.ndarray:  # noqa: E741
    """``(T,)`` predicted miss distance ``(v_l - v_k) x (p_l - p_k) / |v_l - v_k|`` (m; ``+`` for ``"left"``;
    NaN where the relative velocity is 0)."""
    v = np.asarray(velocity_l, float) - np.asarray(velocity_k, float)
    speed = np.hypot(v[..., 0], v[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(speed > 0, _cross(v, np.asarray(l, float) - np.asarray(k, float)) / speed, np.nan)


def circumvention_lead(t, k, l, velocity_k, velocity_l, closest: int, side: str) -> float:  # noqa: E741
    """``t[closest]`` minus the last time at or before it when the signed miss distance was at most
    ``ONSET_FRACTION`` of the distance at ``closest``; NaN if there is none or the side is ``"none"``."""
    if side == "none":
        return float("nan")
    m = miss_distance(k, l, velocity_k, velocity_l)[: closest + 1] * (1.0 if side == "left" else -1.0)
    d_c = float(np.hypot(*(np.asarray(l[closest], float) - np.asarray(k[closest], float))))
    below = np.flatnonzero(m <= ONSET_FRACTION * d_c)  # NaN compares False
    return float(t[closest] - t[below[-1]]) if below.size else float("nan")


def timing_of(lead_s: float) -> str:
    """The :data:`~hriml.data.pedestrians.ONSET_LEAD_S` timing nearest ``lead_s``; ``"none"`` for NaN."""
    if not math.isfinite(lead_s):
        return "none"
    return min(ONSET_LEAD_S, key=lambda name: abs(ONSET_LEAD_S[name] - lead_s))


def _direction(vk: np.ndarray, vl: np.ndarray, min_speed: float) -> tuple[str, float]:
    sk, sl = float(np.hypot(*vk)), float(np.hypot(*vl))
    if min(sk, sl) < min_speed:
        return "standing", float("nan")
    cos = float(np.clip(vk @ vl / (sk * sl), -1.0, 1.0))
    angle = math.degrees(math.acos(cos))
    return ("opposite" if angle > OPPOSITE_ABOVE_DEG else "same" if angle < SAME_BELOW_DEG else "crossing"), angle


# ---------------------------------------------------------------------------------------------------------
# Extraction
# ---------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Rule:
    rate_hz: float
    max_distance_m: float
    approach_m: float
    window_s: float
    min_speed: float

    @property
    def window(self) -> int:
        return max(1, int(round(self.window_s * self.rate_hz)))


def _grid_index(tr: Trajectory, rate_hz: float) -> np.ndarray:
    k = tr.t * rate_hz
    idx = np.round(k).astype(np.int64)
    if len(tr) and (np.abs(k - idx).max() > _ON_GRID_TOL or (np.diff(idx) <= 0).any()):
        raise ValueError(f"extract_encounters: person {tr.person}'s times are not on the grid k / {rate_hz:g} s; "
                         "resample first (PedestrianRecording.resampled(rate_hz))")
    if tr.velocity is None:
        raise ValueError(f"extract_encounters: person {tr.person} has no velocities; resample first")
    return idx


def _runs(idx: np.ndarray) -> list[slice]:
    """Slices of ``idx`` (sorted grid indices) over which it advances by 1."""
    breaks = np.flatnonzero(np.diff(idx) != 1) + 1
    bounds = np.concatenate([[0], breaks, [idx.size]])
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def extract_encounters(trajectories: dict[int, Trajectory], rate_hz: float, *, max_distance_m: float = 2.0,
                       approach_m: float = 1.0, window_s: float = 5.0, min_speed: float = 0.2,
                       scene: str = "") -> list[Encounter]:
    """Every encounter (module docstring) among ``trajectories`` resampled on the grid ``k / rate_hz``, in order
    of (k, l, closest time)."""
    rule = _Rule(rate_hz=finite_number("extract_encounters: rate_hz", rate_hz, 0.0, strict=True),
                 max_distance_m=finite_number("extract_encounters: max_distance_m", max_distance_m, 0.0, strict=True),
                 approach_m=finite_number("extract_encounters: approach_m", approach_m, 0.0, strict=True),
                 window_s=finite_number("extract_encounters: window_s", window_s, 0.0, strict=True),
                 min_speed=finite_number("extract_encounters: min_speed", min_speed, 0.0))
    people = sorted(trajectories)
    index = {p: _grid_index(trajectories[p], rule.rate_hz) for p in people}
    out = []
    for a, pk in enumerate(people):
        for pl in people[a + 1:]:
            if index[pk].size and index[pl].size and _overlap(index[pk], index[pl]):
                out.extend(_pair_encounters(trajectories[pk], trajectories[pl], index[pk], index[pl], rule, scene))
    return out


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(a[0] <= b[-1] and b[0] <= a[-1])


def _pair_encounters(tk: Trajectory, tl: Trajectory, ik: np.ndarray, il: np.ndarray, rule: _Rule,
                     scene: str) -> list[Encounter]:
    common, ak, al = np.intersect1d(ik, il, assume_unique=True, return_indices=True)
    out = []
    for run in _runs(common):
        if run.stop - run.start < 3:
            continue
        sk, sl = ak[run], al[run]
        d = np.hypot(*(tl.xy[sl] - tk.xy[sk]).T)
        peaks, _ = find_peaks(-d, prominence=rule.approach_m, wlen=2 * rule.window + 1)
        for c in peaks[d[peaks] <= rule.max_distance_m]:
            lo, hi = max(0, c - rule.window), min(d.size, c + rule.window + 1)
            out.append(_encounter(tk, tl, sk[lo:hi], sl[lo:hi], int(c - lo), rule, scene))
    return out


def _encounter(tk: Trajectory, tl: Trajectory, sk: np.ndarray, sl: np.ndarray, c: int, rule: _Rule,
               scene: str) -> Encounter:
    t, k, l, vk, vl = tk.t[sk], tk.xy[sk], tl.xy[sl], tk.velocity[sk], tl.velocity[sl]  # noqa: E741
    direction, angle = _direction(vk[c], vl[c], rule.min_speed)
    side = passing_side(k[c], l[c], vk[c], vl[c])
    lead = circumvention_lead(t, k, l, vk, vl, c, side)
    return Encounter(scene=scene, person_k=tk.person, person_l=tl.person, t=t, k=k, l=l, velocity_k=vk,
                     velocity_l=vl, t_closest=float(t[c]), min_distance=float(np.hypot(*(l[c] - k[c]))),
                     direction=direction, angle_deg=angle, side=side, timing=timing_of(lead), lead_s=lead,
                     rate_hz=rule.rate_hz)


def read_encounters(path, rate_hz: float = 10.0, method: str = "pchip", **rule) -> list[Encounter]:
    """Read an ETH / UCY file (:func:`hriml.data.eth_ucy.read_eth_ucy`), resample it to ``rate_hz`` with
    ``method`` and extract its encounters (``rule``: the keywords of :func:`extract_encounters`)."""
    rec = read_eth_ucy(path)
    return extract_encounters(rec.resampled(rate_hz, method), rate_hz, scene=rec.scene, **rule)


# ---------------------------------------------------------------------------------------------------------
# Chains and the rule baseline
# ---------------------------------------------------------------------------------------------------------


def _on_window(tr: Trajectory, grid: np.ndarray, max_gap_s: float) -> tuple[np.ndarray, np.ndarray]:
    """``tr`` linearly interpolated at the grid times inside its span and outside its gaps: (mask, (M, 2))."""
    inside = (grid >= tr.t[0] - 1e-9) & (grid <= tr.t[-1] + 1e-9) & ~in_gaps(tr.t, grid, max_gap_s)
    q = grid[inside]
    return inside, np.column_stack([np.interp(q, tr.t, tr.xy[:, 0]), np.interp(q, tr.t, tr.xy[:, 1])])


def encounter_chain(enc: Encounter, tracks: dict[int, Trajectory] | None = None, *,
                    quantisation_threshold: float = 0.01, validate: bool = True, collapse: bool = True,
                    max_gap_s: float = DEFAULT_MAX_GAP_S, strands_arithmetic: bool = False) -> QTCChain | None:
    """The QTC_C chain of ``enc`` (k, l), stamped with grid times.

    ``tracks=None``: from the encounter's own (annotated) positions. Otherwise ``tracks`` maps
    ``enc.person_k`` and ``enc.person_l`` to their *tracked* trajectories (the caller matches tracks to people);
    both are interpolated linearly at the window's grid times where both exist (not across a gap longer than
    ``max_gap_s``). ``None`` when a person has no track or fewer than 2 common times remain. The QTC keywords
    are :func:`hriml.qsr.qtc.qtc_states`'s (quantisation 0.01 m as ``hriml-train task=qtc_hmm``).
    """
    if tracks is None:
        t, k, l = enc.t, enc.k, enc.l  # noqa: E741
    else:
        if enc.person_k not in tracks or enc.person_l not in tracks:
            return None
        mk, k = _on_window(tracks[enc.person_k], enc.t, max_gap_s)
        ml, l = _on_window(tracks[enc.person_l], enc.t, max_gap_s)  # noqa: E741
        both = mk & ml
        t, k, l = enc.t[both], k[both[mk]], l[both[ml]]  # noqa: E741
    if t.size < 2:
        return None
    return qtc_states(k, l, "qtcc", quantisation_threshold=quantisation_threshold, validate=validate,
                      collapse=collapse, timestamps=t, strands_arithmetic=strands_arithmetic)


def side_vote(chain: QTCChain | None, t_closest: float) -> str:
    """The rule baseline: ``"left"`` if the side symbols c and d of the states stamped at or before
    ``t_closest`` sum below 0, ``"right"`` above 0, ``"none"`` on a tie or without a chain."""
    if chain is None:
        return "none"
    if chain.variant == "qtcb":
        raise ValueError("side_vote: a QTC_B chain has no side symbols; use a qtcc (or qtcbc) chain")
    before = (chain.timestamps <= t_closest + 1e-9) & ~chain.is_b
    s = int(chain.states[before, 2:].astype(np.int64).sum())
    return "left" if s < 0 else "right" if s > 0 else "none"
