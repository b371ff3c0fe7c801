"""The rod's tracks in two rectified images paired: chained from the clamp, aligned by rows.

A track is a stretch of the rod's image met once per rectified row (a dict of ``row``,
``x``, ``width``, ``slope`` arrays, `_reconstruct._tracks`). The tracks of each image are
chained along the curve from the clamp (`chain_tracks`) and the two chains paired so that
paired tracks share the most rows (`align_chains`, `pair_by_row_order`, `extend_pairs`); the
triangulated stretches are chained again in space (`chain_in_space`).
"""

from __future__ import annotations

import numpy as np


def chain_tracks(tracks: list, clamp: np.ndarray) -> list:
    """Tracks in their order along the curve, starting from the one nearest the clamp.

    Each track is oriented from the clamp's side and carries its direction along the rows.
    """
    ends = [np.array([[t["x"][0], t["row"][0]], [t["x"][-1], t["row"][-1]]]) for t in tracks]
    remaining = list(range(len(tracks)))
    chain = []
    point = np.asarray(clamp, dtype=float)
    while remaining:
        dist = [np.linalg.norm(ends[i] - point, axis=1) for i in remaining]
        k = int(np.argmin([d.min() for d in dist]))
        i = remaining.pop(k)
        flip = bool(np.argmin(dist[k]) == 1)
        t = tracks[i]
        if flip:
            t = {key: value[::-1] for key, value in t.items()}
        t["direction"] = 1 if t["row"][-1] >= t["row"][0] else -1
        chain.append(t)
        point = ends[i][0 if flip else 1]
    return chain


def chain_in_space(points: np.ndarray, label: np.ndarray) -> np.ndarray:
    """Order (indices) of the stretches of points (one label each) chained from the clamp.

    Starting from the end nearest the world origin, the next stretch is the one with an end
    nearest the current free end; each is oriented accordingly.
    """
    groups = [np.nonzero(label == k)[0] for k in np.unique(label)]
    ends = [np.array([points[g[0]], points[g[-1]]]) for g in groups]
    remaining = list(range(len(groups)))
    current = np.zeros(3)
    order = []
    while remaining:
        dist = [np.linalg.norm(ends[i] - current, axis=1) for i in remaining]
        k = int(np.argmin([d.min() for d in dist]))
        i = remaining.pop(k)
        flip = bool(np.argmin(dist[k]) == 1)
        g = groups[i][::-1] if flip else groups[i]
        order.append(g)
        current = points[g[-1]]
    return np.concatenate(order)


def pair_by_row_order(a: list, b: list) -> list[tuple[int, int]]:
    """Pairs of tracks voted by the rows met the same number of times in both images.

    In such a row the crossings are paired by their order along the row; each left track
    is paired with the right track it is paired with most often, if that right track also
    votes for it most often.
    """
    def table(chain):
        rows = np.concatenate([t["row"] for t in chain]) if chain else np.zeros(0, int)
        x = np.concatenate([t["x"] for t in chain]) if chain else np.zeros(0)
        label = np.concatenate([np.full(len(t["row"]), k) for k, t in enumerate(chain)]) \
            if chain else np.zeros(0, int)
        order = np.lexsort((x, rows))
        rows, label = rows[order], label[order]
        first = np.searchsorted(rows, rows, side="left")
        rank = np.arange(len(rows)) - first
        count = np.searchsorted(rows, rows, side="right") - first
        return rows, rank, count, label

    if not a or not b:
        return []
    ra, ka, ca, la = table(a)
    rb, kb, cb, lb = table(b)
    key_a = ra * 64 + np.minimum(ka, 63)
    key_b = rb * 64 + np.minimum(kb, 63)
    _, ia, ib = np.intersect1d(key_a, key_b, return_indices=True)
    same = ca[ia] == cb[ib]
    votes = np.zeros((len(a), len(b)), dtype=int)
    np.add.at(votes, (la[ia[same]], lb[ib[same]]), 1)
    pairs = []
    # tracks running opposite ways along the rows are not the same stretch
    votes *= np.equal.outer([t["direction"] for t in a], [t["direction"] for t in b])
    for i in range(len(a)):
        j = int(np.argmax(votes[i]))
        if votes[i, j] > 0 and int(np.argmax(votes[:, j])) == i:
            pairs.append((i, j))
    return pairs


def shared_rows(chains: dict, pairs: list) -> int:
    """Rows shared by the paired tracks."""
    return sum(len(np.intersect1d(chains["left"][i]["row"], chains["right"][j]["row"]))
               for i, j in pairs)


def align_chains(a: list, b: list) -> list[tuple[int, int]]:
    """Pairs of tracks of two chains in order, maximising the rows they share (DP)."""
    n, m = len(a), len(b)
    gain = np.zeros((n, m))
    for i, ta in enumerate(a):
        for j, tb in enumerate(b):
            if ta["direction"] == tb["direction"]:
                gain[i, j] = len(np.intersect1d(ta["row"], tb["row"]))
    best = np.zeros((n + 1, m + 1))
    for i in range(n):
        for j in range(m):
            best[i + 1, j + 1] = max(best[i, j + 1], best[i + 1, j], best[i, j] + gain[i, j])
    pairs, i, j = [], n, m
    while i > 0 and j > 0:
        if gain[i - 1, j - 1] > 0 and best[i, j] == best[i - 1, j - 1] + gain[i - 1, j - 1]:
            pairs.append((i - 1, j - 1))
            i, j = i - 1, j - 1
        elif best[i, j] == best[i - 1, j]:
            i -= 1
        else:
            j -= 1
    return pairs[::-1]


def extend_pairs(a: list, b: list, pairs: list, min_rows: int) -> list[tuple[int, int]]:
    """The pairs, plus unpaired tracks paired with the partner of a neighbour in their chain.

    Where the rod's image crosses itself in one view, its track is split there, while the
    other view may see the same stretch as one track; the one-to-one alignment pairs that
    track with one piece only. An unpaired track next (along its chain) to a paired one is
    paired with the same partner if they run the same way and share at least `min_rows`
    rows that the neighbour does not already use.
    """
    pairs = list(pairs)
    for first, second, swap in ((a, b, False), (b, a, True)):
        changed = True
        while changed:
            changed = False
            paired = {(q if swap else p): (p if swap else q) for p, q in pairs}
            for i, track in enumerate(first):
                if i in paired:
                    continue
                for n in (i - 1, i + 1):
                    if n not in paired:
                        continue
                    j = paired[n]
                    if track["direction"] != second[j]["direction"]:
                        continue
                    used = np.intersect1d(first[n]["row"], second[j]["row"])
                    new = np.setdiff1d(np.intersect1d(track["row"], second[j]["row"]), used)
                    if len(new) >= min_rows and len(np.intersect1d(track["row"], used)) == 0:
                        pairs.append((j, i) if swap else (i, j))
                        changed = True
                        break
                if changed:
                    break
    return pairs
