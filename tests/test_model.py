"""GCM constraint tables: counts (thesis Tables 5.1-5.3) and the structural check."""

import pytest
from specs import cantilever, sixbar

from solver import SpecError, build_model, format_table, solve


def test_sixbar_matches_table_5_3():
    model = build_model(sixbar())
    assert model.n_unknowns == 30 and len(model.rows) == 30
    kinds = [r.kind for r in model.rows]
    # Table 5.3: 6 force rows, 14 compatibility/position rows, 10 angle/moment rows
    assert kinds.count("force") == 6
    assert kinds.count("compatibility") + kinds.count("position") == 14
    assert kinds.count("angle") + kinds.count("moment") == 10
    labels = [r.label for r in model.rows]
    assert "h2 + h3 + h4 = 0" in labels
    assert "v1 - v2 = Fy(J2)" in labels
    assert "M2(1) + M3(1) + M4(1) = 0" in labels


def test_table_text_is_numbered_and_grouped():
    text = format_table(build_model(sixbar()))
    assert "30 unknowns, 30 equations" in text
    assert "Force constraints" in text and "Angle / moment constraints" in text
    assert "(30)" in text


@pytest.mark.parametrize("joint_type, rows", [("clamped", 3 * 2), ("revolute", 3 * 2)])
def test_counts_are_3_per_link_end(joint_type, rows):
    spec = cantilever()
    spec["joints"][1]["type"] = joint_type
    model = build_model(spec)
    assert len(model.rows) == model.n_unknowns == rows


def test_prescribed_displacement_adds_reaction_unknown():
    spec = cantilever()
    spec["loads"] = [{"joint": "J2", "dy": 0.1}]
    model = build_model(spec)
    assert [e.label for e in model.extras] == ["Ry(J2)"]
    assert len(model.rows) == model.n_unknowns == 7


def test_pin_pin_single_link_is_a_mechanism():
    # both ends pinned to ground, a free joint in between: the middle joint J2 of two
    # collinear pinned links is structurally fine, but one link pinned at one end only
    # can swing freely: x, y fixed at J1, nothing fixes its angle -> structurally fine
    # but a zero-stiffness mode; a fully floating link is structurally singular.
    spec = cantilever()
    spec["joints"][0]["ground"] = None
    with pytest.raises(SpecError, match="under-constrained"):
        build_model(spec)


def test_slider_joint_rows():
    spec = cantilever()
    spec["joints"][1]["ground"] = {"slider": [0.0, 1.0]}
    model = build_model(spec)
    assert len(model.rows) == model.n_unknowns
    assert any("slider" in r.label for r in model.rows)


def test_loads_at_one_joint_add_up():
    # two entries setting the same field at one joint: both count (issue 10: one was dropped)
    one = cantilever(P=1.0)
    one["loads"] = [{"joint": "J2", "Fy": 0.7, "M": 0.2}]
    two = cantilever(P=1.0)
    two["loads"] = [{"joint": "J2", "Fy": 0.3, "M": 0.05}, {"joint": "J2", "Fy": 0.4, "M": 0.15}]
    a, b = solve(one), solve(two)
    assert b.joint("J2").dy == pytest.approx(a.joint("J2").dy, abs=1e-12)
    assert b.joint("J2").rotation == pytest.approx(a.joint("J2").rotation, abs=1e-12)
    ra, rb = a.reactions[0], b.reactions[0]
    assert (rb.Fy, rb.M) == pytest.approx((ra.Fy, ra.M), abs=1e-12)
    assert rb.Fy == pytest.approx(-0.7, abs=1e-12)  # global equilibrium with both loads


def test_slider_reaction_counts_every_load_along_it():
    # a propped cantilever: the roller at B holds y; two entries along it and two across it, and a moment
    spec = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"},
                       {"id": "C", "x": 0.5, "y": 0.0},
                       {"id": "B", "x": 1.0, "y": 0.0, "ground": {"slider": [1, 0]}}],
            "links": [{"id": "L1", "start": "A", "end": "C", "EI": 1.0},
                      {"id": "L2", "start": "C", "end": "B", "EI": 1.0}],
            "loads": [{"joint": "B", "Fy": 0.2}, {"joint": "B", "Fy": 0.3}, {"joint": "B", "Fx": 0.1},
                      {"joint": "B", "Fx": -0.3}, {"joint": "C", "Fy": 0.5}, {"joint": "C", "Fy": 0.25}]}
    res = solve(spec)
    assert res.converged, res.message
    total_x = sum(r.Fx for r in res.reactions) - 0.2
    total_y = sum(r.Fy for r in res.reactions) + 1.25
    assert total_x == pytest.approx(0.0, abs=1e-12) and total_y == pytest.approx(0.0, abs=1e-12)


def test_two_prescribed_motions_of_one_field_are_rejected():
    spec = cantilever(P=1.0)
    spec["loads"] = [{"joint": "J2", "dy": 0.1}, {"joint": "J2", "dy": 0.2}]
    with pytest.raises(SpecError) as err:
        build_model(spec)
    assert "loads[1].dy" in str(err.value) and "already has a prescribed dy" in str(err.value)
