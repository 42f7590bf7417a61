"""Result objects: the solver's trusted (unvalidated) construction equals validated construction."""

from specs import cantilever, sixbar

from solver import JointResult, LinkResult, LinkSamples, Reaction, Result, solve
from solver._result import trusted

SCENES = [sixbar(Fy=1.0, tol=1e-6), cantilever(P=2.0, tol=1e-6)]


def _revalidated(res: Result) -> Result:
    return Result.model_validate_json(res.model_dump_json())


def test_trusted_objects_equal_validated_ones():
    for spec in SCENES:
        res = solve(spec)
        again = _revalidated(res)
        assert again.model_dump() == res.model_dump()
        assert again.model_dump_json() == res.model_dump_json()
        assert res.model_fields_set == set(Result.model_fields) and res._state is not None
        for cls, objs in ((LinkSamples, [ln.samples for ln in res.links]), (LinkResult, res.links),
                          (JointResult, res.joints), (Reaction, res.reactions)):
            for obj in objs:
                assert isinstance(obj, cls)
                fresh = cls.model_validate(obj.model_dump())
                assert fresh == obj and fresh.model_dump_json() == obj.model_dump_json()
                assert obj.model_fields_set == set(cls.model_fields)


def test_trusted_builds_a_working_model():
    j = trusted(JointResult, id="A", x=1.0, y=2.0, dx=0.0, dy=0.5, rotation=0.1, link_rotations={"L": 0.1})
    assert j == JointResult(id="A", x=1.0, y=2.0, dx=0.0, dy=0.5, rotation=0.1, link_rotations={"L": 0.1})
    assert j.model_copy(update={"x": 3.0}).x == 3.0 and j.x == 1.0
