"""Thesis App. D, Example 2: a cantilever (EI = 0.08 N m^2, L = 101.6 mm) under a transverse
displacement load dy at its free end, solved by the power series method (degree 4 and 5, one step
per link, i.e. the thesis' algebraic equations) and by GMSM (dop853, error-controlled).

The thesis (Fig. D.2) reports the 5th-order series agreeing with GMSM up to dy = 0.8 L; here the
one-step series loses accuracy well before that (the Maclaurin series about the clamp is evaluated
near its radius of convergence), and a few steps per link restore it.

Run:  .venv/bin/python examples/power_series_appD.py
"""

from solver import solve

L_MM, EI = 101.6, 0.08


def spec(dy_over_L: float, **solver) -> dict:
    return {
        "name": "App. D Ex. 2", "units": {"length": "mm", "force": "N"},
        "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": L_MM, "y": 0.0}],
        "links": [{"id": "L", "start": "A", "end": "B", "EI": EI * 1e6}],   # N mm^2
        "loads": [{"joint": "B", "dy": -dy_over_L * L_MM}],
        "solver": solver,
    }


def compare(fractions=(0.2, 0.4, 0.6, 0.8)) -> list[dict]:
    """Tip x (mm) and the force needed (N) for each dy / L, by GMSM and by the series."""
    rows = []
    for f in fractions:
        ref = solve(spec(f, tol=1e-10))
        row = {"dy/L": f, "x GMSM": ref.joint("B").x, "F GMSM": ref.reactions[-1].Fy}
        for label, opts in (("series4 1 step", {"integrator": "series4", "steps": 1}),
                            ("series5 1 step", {"integrator": "series5", "steps": 1}),
                            ("series5 8 steps", {"integrator": "series5", "steps": 8})):
            r = solve(spec(f, tol=1e-10, segments=1, **opts))
            row[f"x {label}"] = r.joint("B").x if r.converged else float("nan")
            row[f"F {label}"] = r.reactions[-1].Fy if r.converged else float("nan")
        rows.append(row)
    return rows


if __name__ == "__main__":
    for row in compare():
        print("  ".join(f"{k} {v:.4g}" for k, v in row.items()))
