"""Result objects: fields along the links computed on first use; round trips through JSON and pickle."""

import copy
import json
import pickle

import pytest
from pydantic import ValidationError
from specs import cantilever, sixbar

from solver import JointResult, LinkResult, LinkSamples, Reaction, Result, solve

SCENES = [sixbar(Fy=1.0, tol=1e-6), cantilever(P=2.0, tol=1e-6)]
SECTION = {**cantilever(P=2.0, tol=1e-6), "links": [{"id": "L1", "start": "J1", "end": "J2",
                                                      "section": {"E": 2e11, "b": 0.01, "h": 0.001}}]}


def _revalidated(res: Result) -> Result:
    return Result.model_validate_json(res.model_dump_json())


@pytest.mark.parametrize("spec", SCENES, ids=["sixbar", "cantilever"])
def test_link_fields_wait_for_first_use(spec):
    res = solve(spec)
    assert all(ln.samples_given is None and ln.source is not None for ln in res.links)
    holder = res.links[-1].source[0]
    assert holder._values is None
    res.links[0].samples  # noqa: B018 - the access computes every link's fields at once
    assert res.links[0].source is None and holder._values is not None


@pytest.mark.parametrize("spec", SCENES, ids=["sixbar", "cantilever"])
def test_round_trip_through_json(spec):
    res = solve(spec)
    again = _revalidated(res)
    assert again.model_dump() == res.model_dump()
    assert again.model_dump_json() == res.model_dump_json()
    assert again == res
    assert res._state is not None
    for cls, objs in ((LinkSamples, [ln.samples for ln in res.links]), (LinkResult, res.links),
                      (JointResult, res.joints), (Reaction, res.reactions)):
        for obj in objs:
            assert isinstance(obj, cls)
            fresh = cls.model_validate(obj.model_dump())
            assert fresh == obj and fresh.model_dump_json() == obj.model_dump_json()


def test_lazy_and_read_results_compare_equal():
    a, b = solve(SCENES[1]), solve(SCENES[1])
    a.links[0].samples  # noqa: B018 - materialize one of the two
    assert b.links[0].samples_given is None
    b.time = a.time  # (the wall time is the one field that differs)
    assert a == b  # equality reads the fields of both
    assert b.links[0].samples_given is not None


def test_max_abs_m_is_the_largest_sampled_moment():
    res = solve(SCENES[0])
    for ln in res.links:
        assert ln.max_abs_M == pytest.approx(max(abs(m) for m in ln.samples.M), rel=0, abs=1e-15)
        assert ln.max_stress is None


def test_max_stress_from_the_section():
    res = solve(SECTION)
    ln = res.links[0]
    b, h = 0.01, 0.001
    inertia, area = b * h**3 / 12, b * h  # rectangle; the outer fibre at h / 2
    stress = max(abs(m) * (h / 2) / inertia + abs(n) / area for m, n in zip(ln.samples.M, ln.samples.N, strict=True))
    assert ln.max_stress == pytest.approx(stress, rel=1e-12)


def test_pickle_carries_the_values():
    res = solve(SCENES[0])
    back = pickle.loads(pickle.dumps(res))
    assert back.model_dump() == res.model_dump()
    assert back.links[2].samples.x == res.links[2].samples.x


def test_a_link_result_without_its_fields_is_rejected():
    data = solve(SCENES[1]).model_dump()
    del data["links"][0]["samples"]
    with pytest.raises(ValidationError, match="samples"):
        Result.model_validate(data)


def test_the_response_schema_lists_the_link_fields():
    props = Result.model_json_schema(mode="serialization")["$defs"]["LinkResult"]["properties"]
    assert {"samples", "max_abs_M", "max_stress"} <= set(props)


def test_serialized_links_carry_the_fields_and_no_solver_internals():
    link = solve(SCENES[1]).model_dump()["links"][0]
    assert set(link) == {"id", "model", "reason", "h", "v", "length", "segments", "steps", "undeformed", "max_abs_M",
                         "max_stress", "samples", "yield_strength", "fatigue_strength", "safety_factor",
                         "fatigue_safety_factor"}
    for mode in ("validation", "serialization"):
        props = Result.model_json_schema(mode=mode)["$defs"]["LinkResult"]["properties"]
        assert not {"source", "samples_given", "max_abs_M_given", "max_stress_given"} & set(props)


def test_deep_copies_before_the_fields_are_read():
    res = solve(SCENES[0])
    for copied in (copy.deepcopy(res), res.model_copy(deep=True)):
        assert copied.links[1].samples.x == res.links[1].samples.x
        assert copied.links[1].max_abs_M == res.links[1].max_abs_M


def test_round_trip_dumps_keep_the_link_fields():
    res = solve(SCENES[1])
    for data in (res.model_dump(round_trip=True), json.loads(res.model_dump_json(round_trip=True))):
        back = Result.model_validate(data)
        assert back.links[0].samples == res.links[0].samples and back.links[0].max_abs_M == res.links[0].max_abs_M


def test_json_cannot_supply_the_solver_side_source():
    data = solve(SCENES[1]).model_dump()
    data["links"][0]["source"] = [1, 2]
    with pytest.raises(ValidationError):
        Result.model_validate(data)


def test_compute_link_fields_reads_every_link_now():
    res = solve(SCENES[0]).compute_link_fields()
    assert all(ln.source is None and ln.samples_given is not None for ln in res.links)
