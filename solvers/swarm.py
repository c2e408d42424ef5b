"""The building blocks of MOPSO (:mod:`hapsmodel.solvers.mopso`, whose notes describe the
method): the stratified archive update, leader selection, ANND-matched attractors, the
personal-best rule and the velocities carried through a count mutation.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from hapsmodel.exceptions import InvalidInputError
from hapsmodel.solvers.matching import greedy_match_kernel
from hapsmodel.solvers.sorting import (
    crowding_distance,
    dominates,
    fast_non_dominated_sort,
    unique_mask,
)

__all__ = [
    "carry_velocity",
    "matched_targets",
    "select_leaders",
    "update_archive",
    "update_personal_best",
]


# --------------------------------------------------------------------------- archive


def _stratify(counts: NDArray, F: NDArray, members: NDArray[np.int64]) -> NDArray[np.int64]:
    """Members that have the smallest first objective among those sharing count and F[:, 1:]."""
    key = np.column_stack([counts[members], F[members, 1:]])
    # sort by the key, then by the first objective, then by position (stable: first on ties)
    order = np.lexsort((np.arange(len(members)), F[members, 0], *key.T[::-1]))
    k = key[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = np.any(k[1:] != k[:-1], axis=1)
    return np.sort(members[order[first]])


def _truncate(F: NDArray, members: NDArray[np.int64], size: int) -> NDArray[np.int64]:
    """Drop the most crowded member (recomputing crowding) until ``size`` remain."""
    members = members.copy()
    while len(members) > size:
        d = crowding_distance(F[members])
        members = np.delete(members, int(np.argmin(d)))
    return members


def update_archive(
    X: NDArray, counts: NDArray, F: NDArray, CV: NDArray, size: int
) -> NDArray[np.int64]:
    """The stratified archive update (module notes, step 6) of a merged candidate set: for
    every count present, its members in the first front (constrained domination) that has any,
    stratified and truncated.

    Parameters
    ----------
    X : ndarray (K, n_max, d)
        NaN-padded blocks of the candidates (old archive first, then the swarm).
    counts : ndarray (K,)
    F : ndarray (K, n_obj)
    CV : ndarray (K,)
    size : int
        Archive capacity.

    Returns
    -------
    ndarray of int64
        Sorted indices of the candidates that form the new archive.
    """
    counts = np.asarray(counts, np.int64)
    F = np.asarray(F, float)
    CV = np.asarray(CV, float)
    uniq = np.flatnonzero(unique_mask(F, X, counts))
    rank = fast_non_dominated_sort(F[uniq], CV[uniq])
    kept = []
    for n in np.unique(counts[uniq]):  # each count from the first front that has any
        of_count = counts[uniq] == n
        kept.append(uniq[of_count & (rank == rank[of_count].min())])
    members = np.sort(np.concatenate(kept)) if kept else uniq
    return _truncate(F, _stratify(counts, F, members), int(size))


def select_leaders(
    counts: NDArray,
    archive_counts: NDArray,
    crowding: NDArray,
    rng: np.random.Generator,
    current: NDArray | None = None,
) -> NDArray[np.int64]:
    """One archive leader per particle, of the particle's count (``-1`` when there is none).

    A particle whose ``current`` leader is an archive member of its count keeps it. For the
    others, counts are handled in increasing order; for the particles of one count, two
    distinct random candidates of that count meet, the larger crowding wins, a coin decides
    ties. A single candidate is chosen without drawing.

    Parameters
    ----------
    counts : ndarray (P,)
        The particles' counts.
    archive_counts, crowding : ndarray (A,)
        Counts and crowding distances of the archive members.
    rng : numpy.random.Generator
    current : ndarray of int64 (P,), optional
        The particles' leaders so far (archive indices, ``-1`` for none); None: all draw.

    Returns
    -------
    ndarray of int64 (P,)
        Archive index of each particle's leader, ``-1`` without a same-count member.
    """
    counts = np.asarray(counts, np.int64)
    archive_counts = np.asarray(archive_counts, np.int64)
    leaders = np.full(len(counts), -1, dtype=np.int64)
    if current is not None:
        current = np.asarray(current, np.int64)
        valid = (current >= 0) & (current < len(archive_counts))
        safe = np.where(valid, current, 0)
        if len(archive_counts):
            valid &= archive_counts[safe] == counts
        else:
            valid[:] = False
        leaders[valid] = current[valid]
    draw = leaders < 0
    for n in np.unique(counts[draw]):
        who = np.flatnonzero(draw & (counts == n))
        cand = np.flatnonzero(archive_counts == n)
        if len(cand) == 1:
            leaders[who] = cand[0]
        elif len(cand) > 1:
            a = rng.integers(0, len(cand), len(who))
            b = (a + rng.integers(1, len(cand), len(who))) % len(cand)
            coin = rng.random(len(who)) < 0.5
            ca, cb = crowding[cand[a]], crowding[cand[b]]
            a_wins = (ca > cb) | ((ca == cb) & coin)
            leaders[who] = cand[np.where(a_wins, a, b)]
    return leaders


@numba.njit(cache=True)
def _matched_rows(X, counts, T, use, out):  # type: ignore[no-untyped-def]
    match = np.empty(X.shape[1], np.int64)
    for i in range(X.shape[0]):
        if not use[i]:
            continue
        n = counts[i]
        greedy_match_kernel(X[i, :n], T[i, :n], match)
        for j in range(n):
            out[i, j] = T[i, match[j]]


def matched_targets(
    X: NDArray, counts: NDArray, T: NDArray, t_counts: NDArray, use: NDArray
) -> NDArray[np.float64]:
    """Attractor blocks aligned with each particle's blocks by the ANND matching.

    Parameters
    ----------
    X : ndarray (P, n_max, d)
        Particle positions.
    counts : ndarray (P,)
    T : ndarray (P, n_max, d)
        One attractor (personal best or leader) per particle.
    t_counts : ndarray (P,)
    use : ndarray of bool (P,)
        Particles to align; each must have ``t_counts == counts``.

    Returns
    -------
    ndarray (P, n_max, d)
        Row ``j`` of particle ``i`` is ``T[i, m[j]]`` with ``m`` the
        :func:`~hapsmodel.solvers.matching.annd` matching of ``X[i]`` (as ``a``) into
        ``T[i]``; NaN for particles not used and padding rows.
    """
    use = np.asarray(use, dtype=bool)
    counts = np.asarray(counts, np.int64)
    if np.any(np.asarray(t_counts)[use] != counts[use]):
        raise InvalidInputError("matched_targets needs equal counts for the used particles")
    active = np.arange(X.shape[1])[None, :] < counts[:, None]
    if not (
        np.all(np.isfinite(X[active & use[:, None]]))
        and np.all(np.isfinite(T[active & use[:, None]]))
    ):
        raise InvalidInputError("active blocks must be finite")
    out = np.full(X.shape, np.nan)
    _matched_rows(np.ascontiguousarray(X, float), counts, np.ascontiguousarray(T, float), use, out)
    return out


def update_personal_best(
    F: NDArray, CV: NDArray, pbest_F: NDArray, pbest_CV: NDArray, rng: np.random.Generator
) -> NDArray[np.bool_]:
    """Which particles' new positions replace their personal bests.

    A new position replaces the personal best when it dominates it (constrained domination),
    never when the personal best dominates it, and on a fair coin otherwise. One coin per
    particle is drawn every call.

    Returns
    -------
    ndarray of bool (P,)
    """
    new_wins = dominates(F, CV, pbest_F, pbest_CV)
    old_wins = dominates(pbest_F, pbest_CV, F, CV)
    coin = rng.random(len(F)) < 0.5
    return new_wins | (~old_wins & coin)


def carry_velocity(
    old: NDArray, old_v: NDArray, new: NDArray
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Velocity rows of ``new`` blocks: those of identical surviving ``old`` rows, else zero.

    :func:`~hapsmodel.solvers.operators.mutate_count` keeps the surviving blocks unchanged and
    in order and appends new ones, so the survivors are found as an ordered subsequence.

    Parameters
    ----------
    old, old_v : ndarray (n, d)
        Blocks and velocities before the count mutation.
    new : ndarray (n', d)
        Blocks after it.

    Returns
    -------
    v : ndarray (n', d)
    survived : ndarray of bool (n',)
        True for rows found among the old blocks (False: new block, zero velocity).
    """
    v = np.zeros(new.shape)
    survived = np.zeros(len(new), dtype=bool)
    i = 0
    for j in range(len(new)):
        while i < len(old) and not np.array_equal(old[i], new[j]):
            i += 1
        if i == len(old):
            break
        v[j], survived[j] = old_v[i], True
        i += 1
    return v, survived
