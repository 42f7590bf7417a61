"""Hopcroft-Karp matching of the structural check (solver/_matching.py) and ladder-like models."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse import random as sparse_random
from scipy.sparse.csgraph import maximum_bipartite_matching as scipy_matching
from specs import EXAMPLES, cantilever, ladder_spec

import solver._model as model_module
from solver import SpecError, build_model
from solver._matching import hopcroft_karp, maximum_bipartite_matching


def _assert_valid(match: np.ndarray, graph: csr_matrix) -> int:
    """Every matched pair is an edge and no column is used twice; returns the matching size."""
    n_rows, n_cols = graph.shape
    assert match.shape == (n_rows,)
    used = match[match >= 0]
    assert np.all(used < n_cols)
    assert len(set(used.tolist())) == used.size, "a column is matched twice"
    for r in np.flatnonzero(match >= 0):
        assert match[r] in graph.indices[graph.indptr[r]:graph.indptr[r + 1]], f"row {r} matched to a non-edge"
    return int(used.size)


def _assert_bounds(graph: csr_matrix, phases: int, scans: int) -> None:
    n = min(graph.shape)
    assert phases <= 2 * math.sqrt(n) + 1
    assert scans <= graph.nnz * (1 + 2 * phases)


def _scipy_size(graph: csr_matrix) -> int:
    return int(np.count_nonzero(scipy_matching(graph, perm_type="column") >= 0))


def test_random_graphs_match_scipy_size():
    rng = np.random.default_rng(20260911)
    for _ in range(1500):
        n_rows, n_cols = (int(v) for v in rng.integers(0, 13, size=2))
        density = float(rng.uniform(0.0, 0.6))
        graph = sparse_random(n_rows, n_cols, density=density, format="csr", random_state=rng)
        graph.data[:] = 1.0
        res = hopcroft_karp(graph.indptr, graph.indices, graph.shape)
        assert _assert_valid(res.match, graph) == _scipy_size(graph)
        _assert_bounds(graph, res.phases, res.scans)


def test_larger_random_graphs_match_scipy_size():
    rng = np.random.default_rng(7)
    for _ in range(40):
        n_rows, n_cols = (int(v) for v in rng.integers(50, 300, size=2))
        graph = sparse_random(n_rows, n_cols, density=float(rng.uniform(0.002, 0.03)), format="csr",
                              random_state=rng)
        graph.data[:] = 1.0
        res = hopcroft_karp(graph.indptr, graph.indices, graph.shape)
        assert _assert_valid(res.match, graph) == _scipy_size(graph)
        _assert_bounds(graph, res.phases, res.scans)


def test_edge_cases():
    empty = csr_matrix((0, 0))
    assert maximum_bipartite_matching(empty.indptr, empty.indices, empty.shape).shape == (0,)
    no_edges = csr_matrix((3, 4))
    assert maximum_bipartite_matching(no_edges.indptr, no_edges.indices, no_edges.shape).tolist() == [-1, -1, -1]
    # repeated column indices (a non-canonical CSR) are harmless
    match = maximum_bipartite_matching([0, 3, 4], [1, 1, 0, 1], (2, 2))
    assert match.tolist() == [0, 1]
    with pytest.raises(ValueError, match="indptr"):
        maximum_bipartite_matching([0, 1], [0], (2, 2))
    with pytest.raises(ValueError, match="column indices"):
        maximum_bipartite_matching([0, 1, 1], [5], (2, 2))


def _csr(rows: list[list[int]], n_cols: int) -> csr_matrix:
    indptr = np.cumsum([0] + [len(r) for r in rows])
    indices = np.array([c for r in rows for c in r], dtype=int)
    return csr_matrix((np.ones(indices.size), indices, indptr), shape=(len(rows), n_cols))


def test_long_augmenting_path_without_recursion():
    # rows i < n reach columns i and i + 1, the greedy start matches row i to column i; the last
    # row reaches column 0 only, so the one augmenting path runs through all n + 1 rows: far
    # deeper than Python's recursion limit
    n = 5000
    graph = _csr([[i, i + 1] for i in range(n)] + [[0]], n + 1)
    res = hopcroft_karp(graph.indptr, graph.indices, graph.shape)
    assert _assert_valid(res.match, graph) == n + 1
    assert res.phases == 2
    _assert_bounds(graph, res.phases, res.scans)


def _layered_trap(depth: int) -> csr_matrix:
    """A dead end with 2**depth layered paths next to a simple chain that ends at a free column.

    Levels ``L < depth`` of two rows and two columns (``2L``, ``2L + 1``), each row joined to both
    columns of its level and of the next; a chain of rows ``s_i`` joined to columns ``u_i`` and
    ``u_(i+1)``, ``i <= depth``; a last row joined to column 0 (first) and to ``u_0``.  The greedy
    start leaves the last row and ``u_(depth+1)`` free, and the shortest augmenting path runs
    along the chain, but a depth-first search tries the levels first.
    """
    rows = []
    for level in range(depth):
        for _ in range(2):
            cols = [2 * level, 2 * level + 1]
            if level + 1 < depth:
                cols += [2 * level + 2, 2 * level + 3]
            rows.append(cols)
    u0 = 2 * depth
    rows += [[u0 + i, u0 + i + 1] for i in range(depth + 1)]
    rows.append([0, u0])
    return _csr(rows, u0 + depth + 2)


def test_layered_dead_ends_are_visited_once():
    small = _layered_trap(8)
    res = hopcroft_karp(small.indptr, small.indices, small.shape)
    assert _assert_valid(res.match, small) == _scipy_size(small) == small.shape[0]
    # a depth-first search that neither marks dead rows nor resumes a row at its next untried edge
    # walks all 2**depth paths of the dead end (3.1 million edge scans at depth 20)
    graph = _layered_trap(400)
    res = hopcroft_karp(graph.indptr, graph.indices, graph.shape)
    assert _assert_valid(res.match, graph) == graph.shape[0] == graph.shape[1]
    assert res.phases == 2
    _assert_bounds(graph, res.phases, res.scans)


@pytest.fixture
def matching_stats(monkeypatch):
    """Record (shape, nnz, phases, scans) of every structural check."""
    stats = []

    def recording(indptr, indices, shape):
        res = hopcroft_karp(indptr, indices, shape)
        stats.append((tuple(shape), len(indices), res.phases, res.scans))
        return res.match

    monkeypatch.setattr(model_module, "maximum_bipartite_matching", recording)
    return stats


@pytest.mark.parametrize("cells", [33, 133])
def test_ladder_builds(cells, matching_stats):
    # 99 and 399 links: scipy's matching does not finish the first within minutes (scipy issue 26147)
    spec = ladder_spec(cells)
    model = build_model(spec)
    assert len(model.links) == 3 * cells
    assert len(model.rows) == model.n_unknowns == 18 * cells
    (shape, nnz, phases, scans), = matching_stats
    assert shape == (18 * cells, 18 * cells)
    assert phases <= 2 * math.sqrt(18 * cells) + 1
    assert scans <= nnz * (1 + 2 * phases)


@pytest.mark.parametrize("cells", [50, 200])
def test_floating_ladder_rails_are_under_constrained(cells):
    with pytest.raises(SpecError) as info:
        build_model(ladder_spec(cells, ground=False, rungs=False))
    problems = info.value.problems
    under = [(f, m) for f, m in problems if m.startswith("under-constrained")]
    over = [(f, m) for f, m in problems if m.startswith("over-constrained")]
    # (the rows left without a partner follow from the free motion: not reported as redundant, issue 10)
    assert len(under) == 3 and len(over) == 0 and len(problems) == 3
    assert all(f.startswith("links[") and "is not determined" in m for f, m in under)


@pytest.mark.parametrize("cells", [33, 133])
def test_ladder_with_rigid_root_rung_is_over_constrained(cells):
    # the rigid rung R0 between the clamped ground joints B0, T0: 6 end conditions on its
    # x, y and angle; its moment and forces appear in no equation
    with pytest.raises(SpecError) as info:
        build_model(ladder_spec(cells, rigid_root=True))
    problems = info.value.problems
    assert problems[:3] == [
        ("links[0]", f"under-constrained: {q} of link R0 (joints B0, T0) is not determined; "
                     "add a ground or a clamped connection")
        for q in ("M1(0)", "h1", "v1")
    ]
    assert len(problems) == 6
    for field, message in problems[3:]:
        assert field in ("joints[0]", "joints[1]")
        assert message.startswith(f"over-constrained at {'B0' if field == 'joints[0]' else 'T0'}: ")
        assert "1(" in message and message.endswith("is redundant")


def _problems_with(spec: dict, matching) -> list | None:
    saved = model_module.maximum_bipartite_matching
    model_module.maximum_bipartite_matching = matching
    try:
        build_model(spec)
        return None
    except SpecError as exc:
        return exc.problems
    finally:
        model_module.maximum_bipartite_matching = saved


def test_structural_verdicts_agree_with_scipy():
    """On small specs (scipy is fast there) the check raises exactly when it did with scipy,
    with as many under- and over-constrained messages."""

    def with_scipy(indptr, indices, shape):
        graph = csr_matrix((np.ones(len(indices)), indices, indptr), shape=shape)
        return scipy_matching(graph, perm_type="column")

    floating = cantilever()
    floating["joints"][0]["ground"] = None
    specs = [json.loads(p.read_text()) for p in sorted(EXAMPLES.glob("*.json"))] + [floating]
    for n in (1, 2, 5, 8):
        specs += [ladder_spec(n), ladder_spec(n, ground=False, rungs=False), ladder_spec(n, rigid_root=True)]
    raised = 0
    for spec in specs:
        ours = _problems_with(spec, maximum_bipartite_matching)
        theirs = _problems_with(spec, with_scipy)
        assert (ours is None) == (theirs is None), spec["name"]
        if ours is not None and theirs is not None:
            raised += 1
            kinds = [[m.split(":")[0].split(" ")[0] for _, m in p] for p in (ours, theirs)]
            assert kinds[0] == kinds[1], spec["name"]
    assert raised == 9
