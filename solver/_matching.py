"""Maximum bipartite matching (Hopcroft-Karp) for the structural check of the GCM tables.

``scipy.sparse.csgraph.maximum_bipartite_matching`` takes time exponential in the
depth of layered patterns (scipy issue 26147: its depth-first phase never marks a
row whose search failed, so a row reachable along k layered paths is expanded k
times); the constraint tables of ladder-like mechanisms are such patterns.  This
module is a plain Hopcroft-Karp with the dead-end marking that the O(E sqrt(V))
bound needs, iterative (no recursion limit), on a CSR pattern.

Rows are the left vertices, columns the right ones.  Each *phase*

1. runs a breadth-first search from every free row over alternating paths
   (row -> any column -> the row matched to it) and gives every row its layer
   ``dist``; it stops after the first layer ``limit`` that touches a free column;
2. runs a depth-first search from every free row that only steps from layer
   ``d`` to layer ``d + 1`` and ends at a free column from a row of layer
   ``limit``, i.e. only along shortest augmenting paths.  Every row leaves the
   search for the rest of the phase the moment its search is over, successful
   (it is on an augmented path) or not (a dead end), and every row keeps a
   pointer to the next of its edges to try.

Cost of a phase: a row is entered at most once and an edge tried at most once
in each of the two searches, so O(V + E).  The phase augments a maximal set of
vertex-disjoint shortest augmenting paths (a dead row stays dead: augmenting
only rematches columns to rows that have already left the search), so by the
Hopcroft-Karp argument the shortest augmenting path grows by at least 2 from
one phase to the next.  After ``k`` phases the ``s`` augmentations still missing
form ``s`` vertex-disjoint augmenting paths of at least ``k + 1`` rows each, so
``s <= n / (k + 1)`` with ``n = min(n_rows, n_cols)``; taking ``k`` near
``sqrt(n)`` bounds the phases that augment by ``2 sqrt(n)``, and one more phase
finds nothing: at most ``2 sqrt(n) + 1`` phases, O(E sqrt(V)) in all.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["Matching", "hopcroft_karp", "maximum_bipartite_matching"]


class Matching(NamedTuple):
    """Result of :func:`hopcroft_karp`.

    Attributes
    ----------
    match : ndarray of int, shape (n_rows,)
        Column matched to each row, ``-1`` for an unmatched row.
    phases : int
        Hopcroft-Karp phases run, the last one (which finds no augmenting path)
        included; at most ``2 sqrt(min(n_rows, n_cols)) + 1``.
    scans : int
        Edges looked at in all (greedy start, breadth- and depth-first searches);
        at most ``nnz * (1 + 2 * phases)``.
    """

    match: np.ndarray
    phases: int
    scans: int


def _check_csr(indptr: ArrayLike, indices: ArrayLike, shape: tuple[int, int]) -> tuple[list[int], list[int]]:
    n_rows, n_cols = (int(s) for s in shape)
    if n_rows < 0 or n_cols < 0:
        raise ValueError(f"shape must be non-negative, got {shape}")
    ptr = np.asarray(indptr)
    idx = np.asarray(indices)
    if ptr.ndim != 1 or ptr.size != n_rows + 1:
        raise ValueError(f"indptr must have n_rows + 1 = {n_rows + 1} entries, got shape {ptr.shape}")
    if idx.ndim != 1:
        raise ValueError(f"indices must be one-dimensional, got shape {idx.shape}")
    if ptr.size and (ptr[0] != 0 or ptr[-1] != idx.size or np.any(np.diff(ptr) < 0)):
        raise ValueError("indptr must start at 0, be non-decreasing and end at len(indices)")
    if idx.size and (idx.min() < 0 or idx.max() >= n_cols):
        raise ValueError(f"column indices must lie in [0, {n_cols})")
    return [int(p) for p in ptr.tolist()], [int(c) for c in idx.tolist()]


def hopcroft_karp(indptr: ArrayLike, indices: ArrayLike, shape: tuple[int, int]) -> Matching:
    """Maximum cardinality matching of a bipartite graph given as a CSR pattern.

    Parameters
    ----------
    indptr : array_like of int, shape (n_rows + 1,)
        CSR row pointer: the columns adjacent to row ``r`` are
        ``indices[indptr[r]:indptr[r + 1]]``.
    indices : array_like of int, shape (nnz,)
        CSR column indices, each in ``[0, n_cols)``; repeats are allowed.
    shape : (int, int)
        ``(n_rows, n_cols)``.

    Returns
    -------
    Matching
        ``match`` (shape ``(n_rows,)``, the matched column of every row or ``-1``,
        like ``scipy.sparse.csgraph.maximum_bipartite_matching(..., perm_type="column")``),
        the number of phases and of edge scans.  Which maximum matching comes
        out may differ from scipy's; its size does not.

    Raises
    ------
    ValueError
        If ``indptr``/``indices`` are not a CSR pattern of ``shape``.
    """
    ptr, idx = _check_csr(indptr, indices, shape)
    n_rows, n_cols = int(shape[0]), int(shape[1])
    inf = n_rows + n_cols + 1  # larger than any layer
    match_row = [-1] * n_rows  # row -> column
    match_col = [-1] * n_cols  # column -> row
    scans = 0

    # greedy start: each row takes its first free column (any matching will do)
    for r in range(n_rows):
        for k in range(ptr[r], ptr[r + 1]):
            scans += 1
            c = idx[k]
            if match_col[c] < 0:
                match_col[c] = r
                match_row[r] = c
                break

    phases = 0
    dist = [inf] * n_rows
    while True:
        phases += 1
        # --- breadth-first search: layers of alternating paths from the free rows ---
        layer = [r for r in range(n_rows) if match_row[r] < 0]
        for r in range(n_rows):
            dist[r] = 0 if match_row[r] < 0 else inf
        limit = -1
        d = 0
        while layer and limit < 0:
            nxt = []
            for r in layer:
                for k in range(ptr[r], ptr[r + 1]):
                    scans += 1
                    w = match_col[idx[k]]
                    if w < 0:
                        limit = d
                    elif dist[w] == inf:
                        dist[w] = d + 1
                        nxt.append(w)
            layer = nxt
            d += 1
        if limit < 0:
            break  # no augmenting path: the matching is maximum
        # --- depth-first search along layered shortest augmenting paths ---
        nexte = ptr[:-1]  # per row: next edge to try in this phase (a copy)
        augmented = False
        for root in range(n_rows):
            if match_row[root] >= 0 or dist[root] != 0:
                continue
            rows = [root]  # rows on the current path, layers 0, 1, ...
            cols: list[int] = []  # cols[i]: the column leading from rows[i] to rows[i + 1]
            while rows:
                r = rows[-1]
                dr = dist[r]
                k = nexte[r]
                end = ptr[r + 1]
                step = -1
                free = -1
                while k < end:
                    c = idx[k]
                    k += 1
                    scans += 1
                    w = match_col[c]
                    if dr == limit:
                        if w < 0:
                            free = c
                            break
                    elif w >= 0 and dist[w] == dr + 1:
                        step = c
                        break
                nexte[r] = k
                if free >= 0:
                    # augment: rows[i] takes cols[i] (its successor's old column), the last row the free one
                    cols.append(free)
                    for rr, cc in zip(rows, cols, strict=True):
                        match_row[rr] = cc
                        match_col[cc] = rr
                        dist[rr] = inf  # on an augmented path: out of this phase
                    augmented = True
                    break
                if step >= 0:
                    cols.append(step)
                    rows.append(match_col[step])
                else:
                    dist[r] = inf  # dead end for the rest of this phase
                    rows.pop()
                    if cols:
                        cols.pop()
        if not augmented:  # cannot happen (limit >= 0 means a shortest augmenting path exists)
            raise AssertionError("Hopcroft-Karp phase found no augmenting path")
    return Matching(np.asarray(match_row, dtype=np.intp), phases, scans)


def maximum_bipartite_matching(indptr: ArrayLike, indices: ArrayLike, shape: tuple[int, int]) -> np.ndarray:
    """Matched column of every row (``-1`` if unmatched) of a maximum matching.

    Parameters
    ----------
    indptr : array_like of int, shape (n_rows + 1,)
    indices : array_like of int, shape (nnz,)
    shape : (int, int)
        A CSR pattern of shape ``(n_rows, n_cols)``, see :func:`hopcroft_karp`.

    Returns
    -------
    ndarray of int, shape (n_rows,)
    """
    return hopcroft_karp(indptr, indices, shape).match
