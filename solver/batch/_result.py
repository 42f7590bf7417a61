"""A batch's answers as columns (arrays in spec units), one row per case, and their files."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from .._lineload import end_force_change
from .._model import Model
from .._output import _result_static

__all__ = ["BatchResult", "answer_columns", "STATUS_COLUMNS"]

STATUS_COLUMNS = ("case", "status", "converged", "residual", "iterations", "error_estimate", "stable",
                  "negative_modes", "solved_by")


def answer_columns(model: Model, Z: np.ndarray, E: np.ndarray, W: np.ndarray) -> dict[str, np.ndarray]:
    """The result quantities of answers ``Z`` (nc, n) with link end quantities ``E`` (nc, l, 10) at the
    scaled load values ``W`` (nc, nslot) of ``model``, in spec units (the numbers of
    :func:`solver._output.build_result`, vectorized over the cases).

    Columns: ``joint.<id>.{x,y,dx,dy,rotation}``, ``reaction.<id>.{Fx,Fy,M}``,
    ``link.<id>.{h,v,M0,M1}`` (end forces, and the moments at u = 0 and 1), ``unknown.<label>``."""
    st = _result_static(model)
    units, spec = model.units, model.spec
    lf = model.L_ref / units.length
    ff = model.F_ref / units.force
    mf = model.M_ref / units.moment
    nc, nl = E.shape[0], len(model.links)
    Ef = E.reshape(nc, -1)
    out: dict[str, np.ndarray] = {}
    rot = Ef[:, st.end_angles] - st.kappa[None, :]
    for ji, jt in enumerate(spec.joints):
        if model.inverse:
            x = np.full(nc, model.joint_pos[ji, 0] * lf)
            y = np.full(nc, model.joint_pos[ji, 1] * lf)
            r = np.zeros(nc)
        else:
            x, y = Ef[:, st.joint_xy[ji, 0]] * lf, Ef[:, st.joint_xy[ji, 1]] * lf
            r = rot[:, st.joint_angle[ji]]
        out |= {f"joint.{jt.id}.x": x, f"joint.{jt.id}.y": y, f"joint.{jt.id}.dx": x - jt.x,
                f"joint.{jt.id}.dy": y - jt.y, f"joint.{jt.id}.rotation": r}
    if st.react_joints:
        R = Ef @ st.react_matrix.T - W @ st.react_slots.T
        if any(ln.line is not None for ln in model.links):
            R = R + np.stack([st.react_end1 @ end_force_change(model, Z[c], E[c]).ravel() for c in range(nc)])
        for r_i, ji in enumerate(st.react_joints):
            jid = spec.joints[ji].id
            out |= {f"reaction.{jid}.Fx": R[:, 3 * r_i] * ff, f"reaction.{jid}.Fy": R[:, 3 * r_i + 1] * ff,
                    f"reaction.{jid}.M": R[:, 3 * r_i + 2] * mf}
    for ln in model.links:
        i = ln.index
        out |= {f"link.{ln.id}.h": E[:, i, 8] * ff, f"link.{ln.id}.v": E[:, i, 9] * ff,
                f"link.{ln.id}.M0": E[:, i, 1] * mf, f"link.{ln.id}.M1": E[:, i, 5] * mf}
    for k, ex in enumerate(model.extras):
        if ex.kind in ("Fx", "Fy", "M"):
            out[f"unknown.{ex.label}"] = Z[:, 6 * nl + k] * (ff if ex.kind != "M" else mf)
    return out


@dataclass
class BatchResult:
    """The answers of :func:`solve_batch`: one row per case, as named columns.

    Attributes
    ----------
    columns : dict of str to ndarray, each shape (n_cases,)
        ``case``, ``status`` ("converged" / "failed"), ``converged``, ``residual``, ``iterations``,
        ``error_estimate``, ``stable`` (1 stable, 0 unstable or critical, -1 not assessed),
        ``negative_modes`` (-1: not assessed), ``solved_by`` ("batch": the compiled case loop;
        "single": the full single solve), then the case values by path, then the answers
        (:func:`answer_columns`; NaN where a case failed without an answer).
    messages : list of str
        Per case: "" for a converged case solved in the batch loop, else the solve's message.
    time : float
        Wall time of the batch (s).
    notes : list of str
        What the batch chose (discretization, reference case, warm starts).
    """

    columns: dict[str, np.ndarray]
    messages: list[str]
    time: float
    notes: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.columns["case"].shape[0])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def names(self) -> list[str]:
        return list(self.columns)

    @property
    def converged(self) -> np.ndarray:
        return self.columns["converged"]

    def row(self, i: int) -> dict[str, Any]:
        """Case ``i`` as a dict of plain numbers (and its message)."""
        out: dict[str, Any] = {k: v[i].item() if hasattr(v[i], "item") else v[i] for k, v in self.columns.items()}
        out["message"] = self.messages[i]
        return out

    def summary(self) -> str:
        n = len(self)
        ok = int(np.sum(self.converged))
        single = int(np.sum(self.columns["solved_by"] == "single"))
        per = 1e3 * self.time / max(n, 1)
        return (f"{n} cases: {ok} converged, {n - ok} failed; {single} needed a single solve; "
                f"{self.time:.3g} s ({per:.3g} ms per case)")

    def to_csv(self, path: str | Path | IO[str]) -> None:
        """Write the columns (and the messages) as CSV to a file path or an open text stream."""
        if not isinstance(path, str | Path):
            self._write_csv(path)
            return
        with Path(path).open("w", newline="") as fh:
            self._write_csv(fh)

    def _write_csv(self, fh: IO[str]) -> None:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(self.names + ["message"])
        cols = [self.columns[k].tolist() for k in self.names] + [self.messages]
        for row in zip(*cols, strict=True):
            w.writerow([_cell(v) for v in row])

    def to_parquet(self, path: str | Path) -> None:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:  # pragma: no cover - pyarrow is a dependency
            raise RuntimeError("writing Parquet needs pyarrow (pip install pyarrow); or write .csv") from None
        table = pa.table({**{k: v for k, v in self.columns.items()}, "message": self.messages})
        pq.write_table(table, path)

    def write(self, path: str | Path) -> None:
        """Write ``.csv`` or ``.parquet`` by the file's suffix."""
        suffix = Path(path).suffix.lower()
        if suffix == ".parquet":
            self.to_parquet(path)
        elif suffix == ".csv":
            self.to_csv(path)
        else:
            raise ValueError(f"{Path(path).name}: results are written as .csv or .parquet")


def _cell(v: Any) -> Any:
    if isinstance(v, float) and math.isfinite(v):
        return repr(v)  # (round-trips exactly)
    return v
