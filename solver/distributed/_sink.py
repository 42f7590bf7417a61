"""Result files written as the chunks come in: CSV rows appended, Parquet row groups through a pyarrow
``ParquetWriter``, NDJSON lines; and the final rewrite in case order."""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = ["Sink", "output_path", "write_table"]


def output_path(output: str | Path | None, suffixes: Sequence[str]) -> Path | None:
    """``output`` as a Path, checked before any work: a known suffix and an existing folder.

    Raises
    ------
    ValueError
        Naming ``output`` and the suffixes it may have.
    """
    if output is None:
        return None
    if not isinstance(output, str | Path) or not str(output).strip():
        raise ValueError(f"output: {output!r} is not a file path")
    path = Path(output)
    if path.suffix.lower() not in suffixes:
        raise ValueError(f"output: {path.name} has no known suffix: results are written as "
                         f"{', '.join(suffixes[:-1])} or {suffixes[-1]} files")
    if not path.parent.is_dir():
        raise ValueError(f"output: the folder {path.parent} does not exist")
    if path.is_dir():
        raise ValueError(f"output: {path} is a folder")
    return path


def _cell(v: Any) -> Any:
    """A CSV cell: floats by repr (they round-trip exactly), None as empty (as BatchResult.to_csv)."""
    if isinstance(v, float) and math.isfinite(v):
        return repr(v)
    return "" if v is None else v


def _json_value(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None  # (NaN and inf are not JSON)
    return v


def _as_list(v: Any) -> list:
    return v.tolist() if isinstance(v, np.ndarray) else list(v)


class Sink:
    """One result file, written a table at a time (a table: dict of column name to equal-length arrays or lists).

    Parameters
    ----------
    path : Path
        ``.csv``, ``.parquet`` or ``.ndjson``.
    names : sequence of str, optional
        The columns, in order (default: those of the first table).  Columns a table lacks are empty
        (None); columns it has beyond these are dropped from CSV and Parquet (kept in NDJSON).
    schema : pyarrow.Schema, optional
        Parquet: the file's schema (default: inferred from the first table).
    """

    def __init__(self, path: Path, names: Sequence[str] | None = None, schema: Any = None) -> None:
        self.path = path
        self.kind = path.suffix.lower().lstrip(".")
        self.names = list(names) if names is not None else None
        self.schema = schema
        self.rows = 0
        self._fh: IO[str] | None = None
        self._csv: Any = None
        self._parquet: Any = None

    def write(self, table: dict[str, Any]) -> None:
        """Append the rows of ``table``."""
        if not table:
            return
        if self.names is None:
            self.names = list(table)
        n = len(next(iter(table.values())))
        cols = {k: _as_list(table[k]) if k in table else [None] * n for k in self.names}
        if self.kind == "parquet":
            self._write_parquet(cols)
        elif self.kind == "csv":
            if self._fh is None:
                self._fh = self.path.open("w", newline="")
                self._csv = csv.writer(self._fh)
                self._csv.writerow(self.names)
            self._csv.writerows([_cell(v) for v in row] for row in zip(*cols.values(), strict=True))
            self._fh.flush()
        else:
            if self._fh is None:
                self._fh = self.path.open("w")
            given = {k: cols[k] for k in self.names if k in table}  # (a row holds the columns it has)
            given |= {k: _as_list(v) for k, v in table.items() if k not in given}
            self._fh.writelines(json.dumps({k: _json_value(v[i]) for k, v in given.items()}) + "\n"
                                for i in range(n))
            self._fh.flush()
        self.rows += n

    def write_rows(self, rows: Sequence[dict[str, Any]]) -> None:
        """Append ``rows`` (dicts; NDJSON writes each as it is, CSV and Parquet by :attr:`names`)."""
        if not rows:
            return
        if self.kind != "ndjson":
            names = self.names if self.names is not None else list(dict.fromkeys(k for r in rows for k in r))
            self.write({k: [r.get(k) for r in rows] for k in names})
            return
        if self._fh is None:
            self._fh = self.path.open("w")
        self._fh.writelines(json.dumps({k: _json_value(v) for k, v in r.items()}) + "\n" for r in rows)
        self._fh.flush()
        self.rows += len(rows)

    def _write_parquet(self, cols: dict[str, list]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if self.schema is None:
            self.schema = pa.table(cols).schema
        table = pa.table(cols, schema=self.schema)
        if self._parquet is None:
            self._parquet = pq.ParquetWriter(self.path, self.schema)
        self._parquet.write_table(table)

    def close(self) -> None:
        if self._parquet is not None:
            self._parquet.close()
            self._parquet = None
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> Sink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_table(path: Path, table: dict[str, Any] | Sequence[dict[str, Any]], names: Sequence[str] | None = None,
                schema: Any = None) -> None:
    """Write ``table`` (columns, or a list of row dicts) to ``path`` at once, replacing the file only when
    it is complete (a temporary file beside it, renamed)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
    try:
        with Sink(tmp, names, schema) as sink:
            if isinstance(table, dict):
                sink.write(table)
            else:
                sink.write_rows(table)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
