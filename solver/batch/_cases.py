"""Cases of a batch: numeric values of a spec set by path, read from a mapping, a DataFrame or a table file.

A path names one number of the spec's JSON, with list items by position or by ``id``::

    loads[0].Fy            links[L1].EI           joints[J2].x
    links[0].shape.sine[1] links[0].section.h     solver.tol (not a case value: refused)

Load values of the spec's loads (``Fx, Fy, M, dx, dy, rotation``) are *load paths*: the
cases share one set of GCM tables.  Every other path changes the structure's numbers
(rigidity, geometry, shape): each case builds its own tables.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._spec import Spec, SpecError

__all__ = ["Cases", "CasePath", "read_cases", "resolve_path", "spec_data", "MAX_CASES"]

MAX_CASES = 10_000_000       # cases in one batch (its columns stay within a few GB)
LOAD_FIELDS = ("Fx", "Fy", "M", "dx", "dy", "rotation")
_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[[^\]]+\])*)")
_INDEX = re.compile(r"\[([^\]]+)\]")
_REFUSED = ("solver", "dynamics", "units", "name", "description", "reference", "checks", "design")


def spec_data(spec_in: Spec | dict | str | Path) -> dict:
    """The spec as plain JSON data (a copy), for setting values by path."""
    if isinstance(spec_in, Spec):
        return spec_in.model_dump(mode="json", by_alias=True, exclude_unset=True)
    if isinstance(spec_in, dict):
        return copy.deepcopy(spec_in)
    text = spec_in
    if isinstance(spec_in, Path) or not str(spec_in).lstrip().startswith("{"):
        try:
            text = Path(spec_in).read_text()
        except OSError as exc:
            raise SpecError([("", f"cannot read spec file {spec_in}: {exc.strerror}")]) from None
    try:
        data = json.loads(str(text))
    except json.JSONDecodeError as exc:
        raise SpecError([("", f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}")]) from None
    if not isinstance(data, dict):
        raise SpecError([("", "a spec must be a JSON object with joints, links and loads")])
    return data


@dataclass(frozen=True)
class CasePath:
    """One resolved path: the keys into the spec data, and whether it is a load value.

    ``load`` is ``(load_index, field)`` for a load path, else None."""

    text: str
    keys: tuple[str | int, ...]
    load: tuple[int, str] | None

    def get(self, data: dict) -> Any:
        node: Any = data
        for k in self.keys:
            node = node[k]
        return node

    def set(self, data: dict, value: float) -> None:
        node: Any = data
        for k in self.keys[:-1]:
            node = node[k]
        node[self.keys[-1]] = value


def resolve_path(data: dict, text: str, where: str | None = None) -> CasePath:
    """The number of the spec data at path ``text`` (errors at ``where``, default ``cases['<path>']``)."""
    where = f"cases[{text!r}]" if where is None else where
    if not isinstance(text, str) or not text or len(text) > 200:
        raise SpecError([(where, "a case path is text such as 'loads[0].Fy', 'links[L1].EI' or 'joints[J2].x'")])
    keys: list[str | int] = []
    node: Any = data
    for part in text.split("."):
        m = _STEP.fullmatch(part)
        if m is None:
            raise SpecError([(where, f"cannot read {part!r}: write names and [index] or [id], e.g. "
                              "'links[0].shape.sine[1]'")])
        name = m.group(1)
        if not isinstance(node, dict) or name not in node:
            have = sorted(node) if isinstance(node, dict) else []
            raise SpecError([(where, f"the spec has no {name!r} here (it has {', '.join(map(str, have)) or 'nothing'}):"
                              " a case sets a value the spec already gives (add it to the spec first)")])
        keys.append(name)
        node = node[name]
        for idx in _INDEX.findall(m.group(2)):
            if not isinstance(node, list):
                raise SpecError([(where, f"{name} is not a list: drop [{idx}]")])
            pos: int | None = None
            if re.fullmatch(r"\d{1,7}", idx):
                pos = int(idx)
            else:
                pos = next((i for i, item in enumerate(node) if isinstance(item, dict) and item.get("id") == idx), None)
                if pos is None:
                    raise SpecError([(where, f"no item with id {idx!r} in {name}")])
            if not pos < len(node):
                raise SpecError([(where, f"{name} has {len(node)} items: index {pos} is beyond them")])
            keys.append(pos)
            node = node[pos]
    if keys[0] in _REFUSED:
        raise SpecError([(where, f"{keys[0]} is not a case value: cases set numbers of the mechanism (joints, links, "
                          "loads)")])
    if isinstance(node, bool) or not isinstance(node, int | float):
        raise SpecError([(where, f"{text} is {json.dumps(node)[:60]}, not a number: a case sets a numeric value")])
    load = None
    if len(keys) == 3 and keys[0] == "loads" and isinstance(keys[1], int) and keys[2] in LOAD_FIELDS:
        entry = data["loads"][keys[1]]
        if not entry.get("functions") and not isinstance(entry.get(keys[2]), dict):
            load = (keys[1], str(keys[2]))
    return CasePath(text, tuple(keys), load)


@dataclass
class Cases:
    """Validated cases: ``paths`` (p,) and ``values`` (n, p) in spec units."""

    paths: list[CasePath]
    values: np.ndarray

    def __len__(self) -> int:
        return int(self.values.shape[0])

    @property
    def loads_only(self) -> bool:
        return all(p.load is not None for p in self.paths)

    def case_data(self, base: dict, i: int) -> dict:
        """The spec data of case ``i`` (a copy of ``base`` with the case's values set)."""
        data = copy.deepcopy(base)
        for k, p in enumerate(self.paths):
            p.set(data, float(self.values[i, k]))
        return data


def _columns(cases: Any) -> dict[str, Any]:
    """Path -> values from a mapping, a DataFrame (pandas or anything with ``to_dict("list")``) or a file."""
    if isinstance(cases, str | Path):
        return _read_file(Path(cases))
    if hasattr(cases, "to_dict") and hasattr(cases, "columns"):
        return {str(k): v for k, v in cases.to_dict("list").items()}
    if isinstance(cases, Mapping):
        return dict(cases)
    raise SpecError([("cases", f"cases are a mapping of paths to arrays, a DataFrame or a .csv/.parquet file, not "
                      f"{type(cases).__name__}")])


def _read_file(path: Path) -> dict[str, Any]:
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        try:
            import pyarrow.parquet as pq
        except ImportError:
            raise SpecError([("cases", "reading Parquet needs pyarrow (pip install pyarrow); or give a .csv")]) \
                from None
        try:
            return pq.read_table(path).to_pydict()
        except (OSError, ValueError) as exc:
            raise SpecError([("cases", f"cannot read {path}: {exc}")]) from None
    if suffix != ".csv":
        raise SpecError([("cases", f"{path.name}: cases are read from .csv or .parquet files")])
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise SpecError([("cases", f"cannot read {path}: {exc.strerror}")]) from None
    if not rows or not rows[0]:
        raise SpecError([("cases", f"{path.name} is empty: its first row names the paths, one case per row below")])
    head = [h.strip() for h in rows[0]]
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    for n, r in enumerate(body, start=2):
        if len(r) != len(head):
            raise SpecError([("cases", f"{path.name} line {n}: {len(r)} values for {len(head)} columns")])
    return {h: [r[k] for r in body] for k, h in enumerate(head)}


def read_cases(data: dict, cases: Any) -> Cases:
    """Resolve and check the cases against the spec data (paths exist and are numbers, values are finite).

    Raises
    ------
    SpecError
        Naming the path (``cases['loads[0].Fy']``) or the row."""
    cols = _columns(cases)
    cols.pop("case", None)  # (a results table read back: its case numbers are not values)
    if not cols:
        raise SpecError([("cases", "no case columns: give at least one path, e.g. {'loads[0].Fy': [1, 2, 3]}")])
    paths = [resolve_path(data, str(k)) for k in cols]
    seen: dict[tuple, str] = {}
    for p in paths:
        if p.keys in seen:
            raise SpecError([(f"cases[{p.text!r}]", f"the same value as {seen[p.keys]!r}: give each value once")])
        seen[p.keys] = p.text
    arrays = []
    for p, col in zip(paths, cols.values(), strict=True):
        try:
            arr = np.array([col], float) if isinstance(col, int | float) else np.asarray(col, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise SpecError([(f"cases[{p.text!r}]", "values must be numbers")]) from None
        arrays.append(arr)
    n = max(a.size for a in arrays)
    for p, a in zip(paths, arrays, strict=True):
        if a.size not in (1, n):
            raise SpecError([(f"cases[{p.text!r}]", f"{a.size} values where the other paths have {n}: give one value "
                              "(for every case) or one per case")])
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise SpecError([(f"cases[{p.text!r}]", f"case {int(bad[0])} is {a[bad[0]]}: values must be finite")])
    if n == 0:
        raise SpecError([("cases", "no cases: the columns are empty")])
    if n > MAX_CASES:
        raise SpecError([("cases", f"{n} cases (at most {MAX_CASES}): split the batch")])
    values = np.column_stack([np.broadcast_to(a, (n,)) for a in arrays]).astype(float)
    if not math.isfinite(float(np.max(np.abs(values)))):  # pragma: no cover - checked per column above
        raise SpecError([("cases", "values must be finite")])
    return Cases(paths, values)
