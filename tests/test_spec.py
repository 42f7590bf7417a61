"""Bad specs give clear errors that name the field and say how to fix it."""

import copy
import math

import pytest
from specs import cantilever, sixbar

from solver import SpecError, build_model, load_spec, solve


def _error(spec) -> SpecError:
    with pytest.raises(SpecError) as info:
        build_model(spec)
    return info.value


def _fields(err: SpecError) -> list[str]:
    return [f for f, _ in err.problems]


def test_valid_cantilever_loads():
    spec = load_spec(cantilever())
    assert spec.joints[0].ground == "fixed"
    assert spec.solver.method == "gmsm"


def test_dangling_joint():
    spec = cantilever()
    spec["joints"].append({"id": "J9", "x": 3.0, "y": 0.0})
    err = _error(spec)
    assert "joints[2]" in _fields(err)
    assert "not connected to any link" in str(err)


def test_under_constrained_mechanism_names_link():
    spec = cantilever()
    spec["joints"][0]["ground"] = None
    err = _error(spec)
    assert "under-constrained" in str(err)
    assert any(f.startswith("links[0]") for f in _fields(err))
    assert "fixed joint or a slider" in str(err)


def test_zero_length_link():
    spec = cantilever()
    spec["joints"][1]["x"] = 0.0
    err = _error(spec)
    assert "links[0]" in _fields(err)
    assert "zero length" in str(err)


@pytest.mark.parametrize("value", [-0.3, 0.0])
def test_non_positive_EI(value):
    spec = cantilever()
    spec["links"][0]["EI"] = value
    err = _error(spec)
    assert _fields(err) == ["links[0].EI"]
    assert "EI must be > 0" in str(err)


def test_non_closing_curved_link_says_where_it_lands():
    spec = cantilever()
    spec["links"][0]["shape"] = {"type": "arc", "sweep": 1.0}
    spec["links"][0]["length"] = 1.3
    err = _error(spec)
    assert _fields(err) == ["links[0].length"]
    msg = str(err)
    assert "does not close" in msg and "lands at" in msg and "omit 'length'" in msg


def test_global_frame_non_closing_shape():
    spec = cantilever()
    spec["links"][0]["shape"] = {"type": "fourier", "sine": [0.4]}
    spec["links"][0]["eta_frame"] = "global"
    spec["links"][0]["length"] = 1.0
    err = _error(spec)
    assert _fields(err) == ["links[0].shape"]
    assert "lands at" in str(err)


def test_curved_link_length_computed_when_omitted():
    spec = cantilever()
    spec["links"][0]["shape"] = {"type": "arc", "sweep": 1.0}
    model = build_model(spec)
    # arc of sweep 1 rad over a unit chord: L = (1/2) / sin(1/2)
    assert model.links[0].geom.length == pytest.approx(0.5 / math.sin(0.5), rel=1e-13)


def test_unknown_joint_id():
    spec = cantilever()
    spec["links"][0]["end"] = "J7"
    err = _error(spec)
    assert "links[0].end" in _fields(err)
    assert "unknown joint 'J7'" in str(err) and "known joints: J1, J2" in str(err)


def test_unknown_load_joint():
    spec = cantilever()
    spec["loads"][0]["joint"] = "JX"
    assert "loads[0].joint" in _fields(_error(spec))


@pytest.mark.parametrize("path, value", [(("links", 0, "EI"), math.nan), (("joints", 1, "x"), math.inf),
                                         (("loads", 0, "Fy"), -math.inf)])
def test_nan_and_inf_rejected(path, value):
    spec = cantilever()
    target = spec
    for p in path[:-1]:
        target = target[p]
    target[path[-1]] = value
    err = _error(spec)
    field = f"{path[0]}[{path[1]}].{path[2]}"
    assert field in _fields(err)
    assert "finite" in str(err)


def test_unknown_field_is_reported():
    spec = cantilever()
    spec["links"][0]["Ei"] = 2.0
    err = _error(spec)
    assert "links[0].Ei" in _fields(err)
    assert "unknown field" in str(err)


def test_bad_shape_field_path():
    spec = cantilever()
    spec["links"][0]["shape"] = {"type": "fourier", "sine": []}
    assert "links[0].shape.sine" in _fields(_error(spec))


def test_bad_formula_is_reported_at_its_field():
    spec = cantilever()
    spec["links"][0]["shape"] = {"type": "expr", "eta": "open('x')"}
    err = _error(spec)
    assert "links[0].shape.eta" in _fields(err)
    assert "not allowed" in str(err)


def test_force_and_displacement_same_direction():
    spec = cantilever()
    spec["loads"][0]["dy"] = 0.1
    err = _error(spec)
    assert "loads[0]" in _fields(err)
    assert "reaction" in str(err)


def test_moment_on_revolute_joint():
    # a pin between two link ends: the moment has no link to act on
    spec = cantilever()
    spec["joints"].append({"id": "J3", "x": 2.0, "y": 0.0})
    spec["links"].append({"id": "L2", "start": "J2", "end": "J3", "EI": 1.0})
    spec["joints"][1]["type"] = "revolute"
    spec["loads"][0]["M"] = 1.0
    err = _error(spec)
    assert "loads[0].M" in _fields(err)


def test_moment_on_a_pin_with_one_link_acts_on_that_link():
    # (a crank on its bearing): the same as a moment on a clamped tip
    from solver import solve

    spec = cantilever()
    spec["loads"] = [{"joint": "J2", "M": 0.5}]
    clamped = solve(spec)
    spec["joints"][1]["type"] = "revolute"
    pinned = solve(spec)
    assert clamped.converged and pinned.converged
    assert pinned.joints[1].x == pytest.approx(clamped.joints[1].x, abs=1e-12)
    assert pinned.joints[1].y == pytest.approx(clamped.joints[1].y, abs=1e-12)


def test_unknown_method_and_tol_range():
    spec = cantilever()
    spec["solver"]["method"] = "magic"
    assert "solver.method" in _fields(_error(spec))
    spec = cantilever()
    spec["solver"]["tol"] = 1.0
    assert "solver.tol" in _fields(_error(spec))


def test_bad_check_key():
    spec = cantilever()
    spec["checks"] = {"J9.dy": {"max": 1}}
    assert "checks.J9.dy" in _fields(_error(spec))


def test_timoshenko_needs_shear_data():
    spec = cantilever()
    spec["solver"]["model"] = "timoshenko"
    err = _error(spec)
    assert "links[0]" in _fields(err) and "GA" in str(err)


def test_over_constrained_extra_load_is_rejected():
    spec = sixbar()
    spec["loads"].append({"joint": "J1", "Fy": 1.0})
    err = _error(spec)
    assert "loads[1]" in _fields(err)


def test_spec_is_not_mutated():
    spec = sixbar()
    before = copy.deepcopy(spec)
    solve(spec)
    assert spec == before


def test_json_text_and_bad_json():
    import json

    assert load_spec(json.dumps(cantilever())).name == "cantilever"
    with pytest.raises(SpecError, match="not valid JSON"):
        load_spec("{bad json")


def test_no_ground_says_only_what_is_missing():
    # issue 10: an unsupported mechanism reported two spurious "over-constrained" messages besides the real one
    from solver import solve

    with pytest.raises(SpecError) as err:
        solve({"joints": [{"id": "A", "x": 0, "y": 0}, {"id": "B", "x": 1, "y": 0}],
               "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1}], "loads": [{"joint": "B", "Fy": 1}]})
    messages = [m for _, m in err.value.problems]
    assert messages and all(m.startswith("under-constrained") for m in messages)
    assert any("add a fixed joint" in m for m in messages)
