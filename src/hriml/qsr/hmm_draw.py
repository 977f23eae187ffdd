"""Drawing of a trained QTC HMM like seed 003's Fig. 8 (matplotlib only, hand-written layered layout).

Nodes are the QTC states reachable from the start state through transitions above ``min_transition``
(Fig. 8 prunes transitions below 0.15), labelled in the STRANDS notation ``'-,0,+,0'``; edges are those
transitions, labelled with their probability; a self-transition above the threshold is written under the
node's label. Layers are the breadth-first depth from the start state; within a layer nodes are ordered by
the passing side (sum of the c, d symbols: '-' = left above, '+' = right below, so the two paths of Fig. 8
separate), then by the mean position of their parents (one barycentre pass).

Node shading ("a-priori probability of the state", Fig. 8 caption): the expected occupancy under the
trained model, i.e. the expected number of visits to each QTC state before absorption in the end state,
``N = e_start (I - Q)^-1`` with ``Q`` the transitions among start and QTC states, normalised to sum to 1
over the QTC states; darker = more probable. The start and end states are drawn only with
``show_start_end=True``. Nodes carry the QTC state their hidden state stands for, which is what it emits
as long as the emissions stay near-diagonal (models trained on collapsed chains, see ``QTCHMM.fit``).
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np

from hriml.files import atomic_write
from hriml.qsr.hmm import QTCHMM
from hriml.qsr.states import index_state, state_string

__all__ = ["draw_hmm", "expected_occupancy", "pruned_graph"]


def expected_occupancy(hmm: QTCHMM) -> np.ndarray:
    """Share of the expected visits to each QTC state before the end, ``(n_qtc,)`` summing to 1."""
    q = hmm.transmat[: hmm.end, : hmm.end]  # start + QTC states (transient)
    lhs = np.eye(q.shape[0]) - q.T
    rhs = np.zeros(q.shape[0])
    rhs[hmm.start] = 1.0
    try:
        visits = np.linalg.solve(lhs, rhs)
    except np.linalg.LinAlgError:
        visits = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    visits = np.clip(visits[1:], 0.0, None)
    total = visits.sum()
    return visits / total if total > 0 else visits


def pruned_graph(hmm: QTCHMM, min_transition: float = 0.15) -> tuple[dict[int, int], list[tuple[int, int, float]]]:
    """``(depth by hidden state, edges (i, j, p))`` of transitions ``p > min_transition`` reachable from start.

    If nothing leaves the start state above the threshold (e.g. an untrained model), every QTC state with
    an edge above the threshold becomes a root at depth 1.
    """
    a = hmm.transmat
    strong = a > min_transition
    depth = {hmm.start: 0}
    roots = [j for j in np.flatnonzero(strong[hmm.start])]
    if not roots:
        roots = [i for i in range(1, hmm.end) if strong[i, 1 : hmm.end].any()]
    queue = deque()
    for r in roots:
        depth[int(r)] = 1
        queue.append(int(r))
    while queue:
        i = queue.popleft()
        for j in np.flatnonzero(strong[i]):
            if int(j) not in depth:
                depth[int(j)] = depth[i] + 1
                queue.append(int(j))
    edges = [(i, int(j), float(a[i, j])) for i in depth for j in np.flatnonzero(strong[i]) if int(j) in depth]
    return depth, edges


def _side(hmm: QTCHMM, i: int) -> int:
    """Sum of the side symbols c, d (QTC_C; 0 for QTC_B, start, end): '-' (left) sorts above '+'."""
    if not 0 < i < hmm.end or hmm.params.n_symbols < 4:
        return 0
    return int(index_state(i - 1, hmm.params.n_symbols)[2:].sum())


def _label(hmm: QTCHMM, i: int) -> str:
    if i == hmm.start:
        return "start"
    if i == hmm.end:
        return "end"
    return state_string(index_state(i - 1, hmm.params.n_symbols))


def draw_hmm(hmm: QTCHMM, path: str | Path, min_transition: float = 0.15, show_start_end: bool = False,
             title: str | None = None) -> Path:
    """Draw ``hmm`` to a PNG at ``path`` (written atomically); returns the path."""
    from matplotlib.figure import Figure  # no pyplot: no global backend or figure state

    depth, edges = pruned_graph(hmm, min_transition)
    keep = {i for i in depth if show_start_end or i not in (hmm.start, hmm.end)}
    edges = [(i, j, p) for i, j, p in edges if i in keep and j in keep]
    occupancy = expected_occupancy(hmm)

    layers: dict[int, list[int]] = {}
    for i in sorted(keep, key=lambda n: (depth[n], n)):
        layers.setdefault(depth[i], []).append(i)
    pos: dict[int, tuple[float, float]] = {}
    for d in sorted(layers):
        nodes = layers[d]
        parents = {n: [pos[i][1] for i, j, _ in edges if j == n and i in pos and i != n] for n in nodes}
        nodes.sort(key=lambda n: (_side(hmm, n), -np.mean(parents[n]) if parents[n] else 0.0, n))
        for k, n in enumerate(nodes):
            pos[n] = (float(d), (len(nodes) - 1) / 2.0 - k)

    height = max([len(v) for v in layers.values()] + [1])
    fig = Figure(figsize=(max(4.0, 2.2 * len(layers)), max(3.0, 1.1 * height)))
    ax = fig.add_subplot()
    peak = max([occupancy[n - 1] for n in keep if 0 < n < hmm.end] + [1e-12])
    for n in keep:
        shade = occupancy[n - 1] / peak if 0 < n < hmm.end else 0.0
        grey = 1.0 - 0.75 * shade
        text = _label(hmm, n)
        self_p = hmm.transmat[n, n]
        if self_p > min_transition and n != hmm.end:
            text += f"\n(self {self_p:.2f})"
        ax.text(*pos[n], text, ha="center", va="center", fontsize=8, family="monospace",
                color="white" if grey < 0.5 else "black",
                bbox=dict(boxstyle="round,pad=0.4", fc=(grey, grey, grey), ec="black"), zorder=3)
    xs = [p[0] for p in pos.values()] or [0.0]
    ys = [p[1] for p in pos.values()] or [0.0]
    ax.set_xlim(min(xs) - 0.6, max(xs) + 0.6)
    ax.set_ylim(min(ys) - 0.8, max(ys) + 0.8)
    ax.axis("off")
    ax.set_title(title or f"QTC HMM: transitions > {min_transition:g}; shading = expected occupancy",
                 fontsize=9)
    fig.tight_layout()
    to_display, to_data = ax.transData.transform, ax.transData.inverted().transform
    for i, j, p in edges:
        if i == j:
            continue
        rad = 0.0 if pos[j][0] > pos[i][0] else 0.4
        ax.annotate("", xy=pos[j], xytext=pos[i], zorder=2,
                    arrowprops=dict(arrowstyle="-|>", color="0.3", shrinkA=22, shrinkB=22,
                                    connectionstyle=f"arc3,rad={rad}"))
        # label on the drawn curve (matplotlib's arc3 control point, in display coordinates): at 40 % of
        # a straight edge, so edges converging on one node keep their labels apart; mid-curve otherwise
        (x0, y0), (x1, y1) = to_display(pos[i]), to_display(pos[j])
        cx, cy = (x0 + x1) / 2 + rad * (y1 - y0), (y0 + y1) / 2 - rad * (x1 - x0)
        u = 0.5 if rad else 0.4
        lx = (1 - u) ** 2 * x0 + 2 * u * (1 - u) * cx + u**2 * x1
        ly = (1 - u) ** 2 * y0 + 2 * u * (1 - u) * cy + u**2 * y1
        ax.text(*to_data((lx, ly)), f"{p:.2f}", fontsize=7, ha="center", va="center", color="0.1",
                bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.8), zorder=4)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
    return Path(path)
