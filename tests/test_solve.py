"""End-to-end accuracy of solve() against closed forms (tests/reference/frisch_fay.py)."""

import math

import numpy as np
import pytest
from reference.frisch_fay import cantilever_tip, circle_under_end_moment
from specs import cantilever

from solver import METHODS, solve
from solver._solve import cached_model, richardson_extrapolation
from solver._spec import Spec, SpecError, load_spec

# (k = P L^2 / EI, force direction alpha): several magnitudes and directions
TIP_CASES = [(0.5, math.pi / 2), (1.0, math.pi / 2), (3.0, math.pi / 2), (10.0, math.pi / 2),
             (2.0, math.pi / 4), (5.0, 3 * math.pi / 4), (4.0, -math.pi / 3), (8.0, 0.95 * math.pi)]
ITERATIONS_PER_LOAD_STEP = 8
REFINEMENT_ITERATIONS = 20


def _tip_error(res, P, alpha, L=1.0, EI=1.0, M0=0.0):
    x, y, th = cantilever_tip(P, alpha, L, EI, M0)
    tip = res.joint("J2")
    return max(math.hypot(tip.x - x, tip.y - y) / L, abs(tip.rotation - th))


@pytest.mark.parametrize("k, alpha", TIP_CASES)
def test_frisch_fay_tip_at_tol_1e10(k, alpha):
    res = solve(cantilever(P=k, alpha=alpha, tol=1e-10))
    assert res.converged, res.message
    assert res.iterations <= ITERATIONS_PER_LOAD_STEP * res.load_steps + REFINEMENT_ITERATIONS
    assert _tip_error(res, k, alpha) <= 1e-9


@pytest.mark.parametrize("tol", [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10])
@pytest.mark.parametrize("k", [1.0, 10.0])
def test_error_below_tol_across_tolerances(tol, k):
    res = solve(cantilever(P=k, tol=tol))
    assert res.converged
    assert _tip_error(res, k, math.pi / 2) <= tol
    assert res.error_estimate is not None and res.error_estimate <= tol


def test_looser_tol_takes_fewer_steps():
    coarse = solve(cantilever(P=5.0, tol=1e-4))
    fine = solve(cantilever(P=5.0, tol=1e-10))
    assert coarse.links[0].steps * coarse.links[0].segments < fine.links[0].steps * fine.links[0].segments


def test_dimensional_units_and_scale():
    # Table 2.3 parameters: EI = 0.08 N m^2, F = 15 N, L = 101.6 mm, alpha = 90 deg
    spec = cantilever(P=15.0, L=101.6, EI=0.08e6, tol=1e-10)
    spec["units"] = {"length": "mm", "force": "N"}
    res = solve(spec)
    x, y, th = cantilever_tip(15.0, math.pi / 2, 0.1016, 0.08)
    tip = res.joint("J2")
    assert abs(tip.x - x * 1e3) < 1e-9 * 101.6 and abs(tip.y - y * 1e3) < 1e-9 * 101.6
    assert res.reactions[0].Fy == pytest.approx(-15.0, rel=1e-12)
    # root moment of the clamped joint: the moment of the tip force about the root
    assert res.reactions[0].M == pytest.approx(-15.0 * tip.x, rel=1e-9)


@pytest.mark.parametrize("turns", [0.25, 0.5, 1.0])
def test_end_moment_is_an_exact_circle(turns):
    EI, L = 2.0, 1.5
    M = 2 * math.pi * turns * EI / L
    spec = cantilever(P=0.0, L=L, EI=EI, M=M, tol=1e-10)
    spec["loads"] = [{"joint": "J2", "M": M}]
    res = solve(spec)
    assert res.converged
    s = res.links[0].samples
    x, y, psi = circle_under_end_moment(M, L, EI, np.asarray(s.u) * L)
    assert np.max(np.hypot(np.asarray(s.x) - x, np.asarray(s.y) - y)) <= 1e-9 * L
    np.testing.assert_allclose(s.M, M, rtol=1e-9)
    if turns == 1.0:
        tip = res.joint("J2")
        assert math.hypot(tip.x, tip.y) <= 1e-9 * L  # M = 2 pi EI / L closes a full circle
        assert tip.rotation == pytest.approx(2 * math.pi, abs=1e-9)


def test_tip_force_and_moment():
    res = solve(cantilever(P=2.0, alpha=math.pi / 2, M=-0.7, tol=1e-10))
    assert _tip_error(res, 2.0, math.pi / 2, M0=-0.7) <= 1e-9


def test_internal_forces_along_link():
    k = 3.0
    res = solve(cantilever(P=k, alpha=math.pi / 2, tol=1e-10))
    ln = res.links[0]
    assert ln.h == pytest.approx(0.0, abs=1e-12) and ln.v == pytest.approx(k, rel=1e-12)
    s = ln.samples
    tip = res.joint("J2")
    # bending moment of a tip force about each section: M(u) = P (x_tip - x(u))
    np.testing.assert_allclose(s.M, k * (tip.x - np.asarray(s.x)), atol=1e-9)
    # axial force N = v sin(theta), shear V = v cos(theta)
    np.testing.assert_allclose(s.N, k * np.sin(s.theta), atol=1e-12)
    np.testing.assert_allclose(s.V, k * np.cos(s.theta), atol=1e-12)


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_method_solves_the_cantilever(method):
    res = solve(cantilever(P=2.0, tol=1e-9, method=method))
    assert res.converged, res.message
    assert res.method == method
    assert _tip_error(res, 2.0, math.pi / 2) <= 1e-8


def test_continuation_reaches_large_loads():
    k = 200.0
    res = solve(cantilever(P=k, tol=1e-8))
    assert res.converged and res.load_steps > 1
    assert _tip_error(res, k, math.pi / 2) <= 1e-7


def test_non_convergence_is_a_result_with_residual():
    res = solve(cantilever(P=50.0, tol=1e-10, max_iterations=2, continuation=False))
    assert res.status == "failed"
    assert res.residual > 1e-10 and math.isfinite(res.residual)
    assert res.iterations <= 2
    assert res.message


def test_tapered_link_against_independent_quadrature():
    """Linear taper I(u)/I(0) = 1 - u/2 under a small tip force: linear theory
    deflection  P L^3/EI0 * int_0^1 (1-u)^2 / (1 - u/2) du."""
    P = 1e-4
    spec = cantilever(P=P, tol=1e-12)
    spec["links"][0]["taper"] = 0.5
    res = solve(spec)
    u = np.linspace(0, 1, 200001)
    f = (1 - u) ** 2 / (1 - u / 2)
    lin = P * float(np.sum((f[1:] + f[:-1]) / 2) * (u[1] - u[0]))
    assert res.joint("J2").dy == pytest.approx(lin, rel=1e-6)


def test_checks_are_evaluated():
    spec = cantilever(P=1.0)
    spec["checks"] = {"J2.dy": {"min": 0.3, "max": 0.31}, "J1.Ry": {"max": -2.0}}
    res = solve(spec)
    by = {c.key: c for c in res.checks}
    assert by["J2.dy"].ok and not by["J1.Ry"].ok
    assert not res.checks_ok


def test_pinned_four_bar_mechanism_is_reported_with_its_free_motion():
    joints = [{"id": "A", "x": 0, "y": 0, "type": "revolute", "ground": "fixed"},
              {"id": "B", "x": 0, "y": 1, "type": "revolute"}, {"id": "C", "x": 1, "y": 1, "type": "revolute"},
              {"id": "D", "x": 1, "y": 0, "type": "revolute", "ground": "fixed"}]
    links = [{"id": "L1", "start": "A", "end": "B", "EI": 1}, {"id": "L2", "start": "B", "end": "C", "EI": 1},
             {"id": "L3", "start": "C", "end": "D", "EI": 1}]
    res = solve({"joints": joints, "links": links, "loads": [{"joint": "B", "Fx": 1.0}]})
    assert res.status == "failed"
    assert "zero-stiffness mode" in res.message and "free motion involves" in res.message
    assert "(L1)" in res.message or "(L3)" in res.message


# --------------------------------------------------------------------------- error-control edge cases
FOURBAR_PINNED = {
    "joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed", "type": "revolute"},
               {"id": "B", "x": 0, "y": 1, "type": "revolute"}, {"id": "C", "x": 1, "y": 1, "type": "revolute"},
               {"id": "D", "x": 1, "y": 0, "ground": "fixed", "type": "revolute"}],
    "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1}, {"id": "L2", "start": "B", "end": "C", "EI": 1},
              {"id": "L3", "start": "C", "end": "D", "EI": 1}],
}


def test_zero_load_on_a_mechanism_is_a_result_without_estimate():
    """The undeformed pinned four-bar is an equilibrium at zero load, but its Jacobian is singular: the
    step-doubling estimate cannot be formed; the solve says so instead of raising, and without an estimate
    the answer is not called converged."""
    res = solve({**FOURBAR_PINNED, "loads": [{"joint": "B", "Fx": 0.0}]})
    assert res.status == "failed" and res.error_estimate is None
    assert "no error estimate" in res.message
    assert res.joint("B").dx == pytest.approx(0.0, abs=1e-12)


def test_step_cap_reports_the_estimate_above_tol():
    """A low-order series cannot reach tol 1e-8 within the step cap: the estimate must say so (and bound
    the actual error) rather than compare the capped grid with itself."""
    x, y, _ = cantilever_tip(3.0, math.pi / 2)
    res = solve(cantilever(P=3.0, tol=1e-8, integrator="series2"))
    tip = res.joint("J2")
    err = math.hypot(tip.x - x, tip.y - y)
    assert res.error_estimate is not None and res.error_estimate > 1e-8
    assert "exceeds tol" in res.message and res.status == "failed"  # (within tol or not converged)
    assert err <= res.error_estimate


def test_richardson_extrapolation_removes_the_leading_term():
    # x(h) = 1 + h^p + h^(p + 1): extrapolating h = 0.1 and 0.05 leaves an O(h^(p + 1)) error
    p = 4
    x = {h: 1.0 + h**p + h ** (p + 1) for h in (0.1, 0.05)}
    z, E = richardson_extrapolation(np.array([x[0.1]]), np.array([x[0.05]]), np.full((1, 10), x[0.1]),
                                    np.full((1, 10), x[0.05]), p)
    expected = -(0.05 ** (p + 1)) * 2.0**p / (2.0**p - 1.0)  # what is left of the h^(p+1) terms
    assert z[0] - 1.0 == pytest.approx(expected, rel=1e-9)
    assert abs(z[0] - 1.0) < 0.1 * abs(x[0.05] - 1.0)
    assert np.all(E == z[0])


@pytest.mark.parametrize("tol", [1e-3, 1e-6, 1e-9])
def test_the_answer_beats_the_fixed_grid_it_was_checked_on(tol):
    # the default answers with the extrapolation of the verified grid and its doubling: more accurate
    # (against Frisch-Fay) than the doubled grid alone, at every tol (the coarse solve only meets
    # tol's residual; the estimate step makes it exact before extrapolating)
    res = solve(cantilever(P=1.0, tol=tol))
    fixed = solve(cantilever(P=1.0, tol=1e-12, steps=res.links[0].steps, segments=res.links[0].segments))
    # (the fixed grid solves its equations to 1e-12, but is coarser than tol 1e-12 asks: its own estimate says so)
    assert res.converged and fixed.residual <= 1e-12 and fixed.error_estimate is not None
    err, err_fixed = _tip_error(res, 1.0, math.pi / 2), _tip_error(fixed, 1.0, math.pi / 2)
    assert err < 0.5 * err_fixed
    assert res.error_estimate is not None and err <= res.error_estimate


def test_model_cache_reuses_the_tables_for_new_load_values():
    m1, w1 = cached_model(cantilever(P=1.0, tol=1e-7))
    m3, w3 = cached_model(cantilever(P=3.0, tol=1e-7))
    assert m1 is m3
    assert np.allclose(w3, 3.0 * w1, rtol=0, atol=1e-15) and np.any(w1 != 0)
    # the answer through the cache equals the answer of a spec validated the long way
    direct = solve(load_spec(cantilever(P=3.0, tol=1e-7)))
    cached = solve(cantilever(P=3.0, tol=1e-7))
    assert cached.joint("J2").x == direct.joint("J2").x and cached.joint("J2").y == direct.joint("J2").y


def test_model_cache_keys_everything_but_the_load_values():
    base, _ = cached_model(cantilever(P=1.0, tol=1e-7))
    assert cached_model(cantilever(P=1.0, EI=2.0, tol=1e-7))[0] is not base
    assert cached_model(cantilever(P=1.0, M=0.5, tol=1e-7))[0] is not base  # another load field is given
    assert cached_model(cantilever(P=1.0, tol=1e-6))[0] is not base


@pytest.mark.parametrize("value", [float("nan"), "abc", None])
def test_a_bad_load_value_on_a_cached_structure_names_the_field(value):
    cached_model(cantilever(P=1.0, alpha=math.pi / 3, tol=1e-7))
    bad = cantilever(P=1.0, alpha=math.pi / 3, tol=1e-7)
    bad["loads"][0]["Fy"] = value
    if value is None:  # no longer a load on Fy: another structure, still valid (Fx remains)
        assert solve(bad).converged
        return
    with pytest.raises(SpecError, match=r"loads\[0\]\.Fy"):
        solve(bad)


def test_values_that_are_not_plain_json_take_the_validating_path():
    spec = cantilever(P=2.0, tol=1e-7)
    spec["links"][0]["EI"] = np.float64(1.0)
    spec["loads"][0]["Fy"] = np.float64(2.0)
    res = solve(spec)
    assert res.converged and _tip_error(res, 2.0, math.pi / 2) <= 1e-7


def test_compiled_entry_points_release_the_gil():
    # server threads solve while the event loop runs: the compiled calls must not hold the GIL
    from solver import _continuation, _newton, _post, _shooting

    for fn in (_continuation.run_continuation, _newton.run_iteration, _shooting.step_doubling, _shooting._all_flows,
               _shooting._assemble, _post.sample_fields):
        assert fn.targetoptions.get("nogil") is True, fn


def test_warm_up_compiles_every_kernel_python_calls():
    # a time limit must never count compilation: after warm_up, no Python-level call compiles
    from solver import _continuation, _newton, _post, _shooting, warm_up

    warm_up()
    for fn in (_continuation.run_continuation, _newton.run_iteration, _shooting.step_doubling, _shooting._all_flows,
               _shooting._assemble, _shooting._end_quantities, _post.sample_fields):
        assert fn.signatures, fn


def test_a_spec_keeps_no_model_instance_its_caller_can_change():
    from solver._spec import SolverOptions

    options = SolverOptions(tol=1e-8)
    spec = cantilever(P=1.0)
    spec["solver"] = options
    first = solve(spec)
    options.tol = 1e-3
    again = cantilever(P=1.0)
    again["solver"] = SolverOptions(tol=1e-8)
    assert solve(again).tol == first.tol == 1e-8


def test_large_systems_continue_with_the_secant_predictor():
    # 120 shooting segments: more unknowns than DENSE_LIMIT, so later load steps predict by the secant
    from solver._shooting import DENSE_LIMIT

    res = solve(cantilever(P=10.0, tol=1e-8, segments=120))
    assert res.converged, res.message
    assert res._state.z.size > DENSE_LIMIT and res.load_steps > 1
    assert _tip_error(res, 10.0, math.pi / 2) <= 1e-8


def test_discretization_beyond_the_step_budget_is_a_spec_error_and_samples_are_bounded():
    from solver._output import MAX_SAMPLES
    from solver._solve import MAX_TOTAL_STEPS

    spec = cantilever(P=0.5)
    spec["solver"].update(segments=400, steps=4000)
    with pytest.raises(SpecError, match="solver.steps"):
        solve(spec)
    spec["solver"].update(segments=50, steps=4000)  # 200000 steps: allowed, but the answer is thinned
    assert 50 * 4000 <= MAX_TOTAL_STEPS
    r = solve(spec)
    assert r.converged and len(r.links[0].samples.u) == MAX_SAMPLES
    assert r.links[0].samples.u[0] == 0.0 and r.links[0].samples.u[-1] == pytest.approx(1.0)


def test_a_follower_flag_is_part_of_the_cached_structure():
    # two specs that differ only in "follower" are different mechanisms (not one model with other loads)
    base = cantilever(P=2.0, alpha=math.pi / 2)
    dead = solve(Spec.model_validate(base))
    moving = solve(Spec.model_validate({**base, "loads": [{**base["loads"][0], "follower": True}]}))
    assert dead.stability is not None and moving.stability is None
    assert abs(dead.joint("J2").x - moving.joint("J2").x) > 1e-3


def test_axial_force_between_two_supports_is_indeterminate_without_ea():
    # a straight inextensible link between two fixed supports: any axial force is an equilibrium
    spec = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 1.0, "y": 0.0,
                                                                         "ground": "fixed"}],
            "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0}], "loads": []}
    res = solve(spec)
    assert res.status == "failed" and "statically indeterminate" in res.message and "h1" in res.message
    res = solve({**spec, "links": [{**spec["links"][0], "EA": 100.0}], "solver": {"model": "extensible"}})
    assert res.converged and res.links[0].h == pytest.approx(0.0, abs=1e-12)


def test_a_moment_on_a_clamped_support_goes_into_its_reaction():
    # (it used to be dropped: the reactions then did not balance the applied loads)
    spec = cantilever(P=0.5)
    base = solve(spec).reactions[0].M
    spec["loads"].append({"joint": "J1", "M": 0.3})
    assert solve(spec).reactions[0].M == pytest.approx(base - 0.3, abs=1e-12)


def test_a_follower_force_at_a_joint_with_a_prescribed_motion_is_rejected():
    spec = cantilever(P=0.5)
    spec["loads"] = [{"joint": "J2", "Fy": 0.5, "follower": True}, {"joint": "J2", "dx": 0.1}]
    with pytest.raises(SpecError, match="follower"):
        solve(spec)


def test_a_system_too_large_to_factor_is_refused_before_allocating():
    # 100 links x 400 segments: 160200 unknowns whose band (the segments of a link share its forces) would
    # take gigabytes; a clear error instead of a MemoryError (or the OOM killer)
    spec = {"joints": [{"id": "J0", "x": 0.0, "y": 0.0, "ground": "fixed"}]
            + [{"id": f"J{i}", "x": i / 100, "y": 0.0} for i in range(1, 101)],
            "links": [{"id": f"L{i}", "start": f"J{i}", "end": f"J{i + 1}", "EI": 1.0} for i in range(100)],
            "loads": [{"joint": "J100", "Fy": 1.0}], "solver": {"segments": 400}}
    with pytest.raises(SpecError, match="solver.segments"):
        solve(spec)


def test_reactions_count_the_moment_of_a_pin_with_a_prescribed_rotation():
    # a revolute support whose one link has a prescribed rotation carries a moment reaction
    spec = {"joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed", "type": "revolute"},
                       {"id": "B", "x": 1.0, "y": 0.0}],
            "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0}],
            "loads": [{"joint": "A", "rotation": 0.2}, {"joint": "B", "Fy": 0.1}]}
    res = solve(spec)
    tip = res.joint("B")
    assert res.converged and res.reactions[0].M == pytest.approx(-tip.x * 0.1, abs=1e-12)


def test_a_section_whose_rigidity_overflows_is_a_field_error():
    spec = cantilever()
    spec["links"][0].pop("EI")
    spec["links"][0]["section"] = {"E": 2e11, "b": 0.01, "h": 1e300}
    with pytest.raises(SpecError, match=r"links\[0\]\.section"):
        solve(spec)


def test_solves_have_a_default_time_limit():
    assert load_spec(cantilever()).solver.time_limit == 10.0
    assert load_spec({**cantilever(), "solver": {"time_limit": None}}).solver.time_limit is None


def test_auto_models_the_axial_strain_where_the_elastica_is_singular():
    # issue 10: a straight link between two supports has an undetermined axial force in the inextensible
    # model; with its EA known (a section) "auto" solves it as extensible and says why, and for a small
    # moment the end rotation is the linear M L / (3 EI) up to the membrane stiffening
    spec = {"joints": [{"id": "A", "x": 0, "y": 0, "ground": "fixed", "type": "revolute"},
                       {"id": "B", "x": 1, "y": 0, "ground": "fixed", "type": "revolute"}],
            "links": [{"id": "L", "start": "A", "end": "B", "section": {"E": 2e9, "b": 0.01, "h": 0.01}}],
            "loads": [{"joint": "A", "M": 1e-4}], "solver": {"tol": 1e-9}}
    res = solve(spec)
    assert res.converged and res.links[0].model == "extensible"
    EI = 2e9 * 0.01 * 0.01**3 / 12
    assert res.joints[0].rotation == pytest.approx(1e-4 / (3 * EI), rel=1e-3)
    inextensible = solve({**spec, "solver": {"tol": 1e-9, "model": "elastica"}})
    assert not inextensible.converged and "singular" in inextensible.message


def test_a_long_chain_converges_at_rounding_level_tolerances():
    # issue 10: a 400-link chain at tol 1e-12 stalled in its first load steps ("line search failed"): its residual
    # cannot fall below ~n eps (5.7e-14 here) while the iteration's residual target is 5e-15; an iterate within
    # ROUNDING_FACTOR of that target whose correction does not decrease the residual is converged at rounding
    # level, and the error estimate judges the answer
    n = 400
    joints = [{"id": f"J{k}", "x": k / n, "y": 0.0, **({"ground": "fixed"} if k == 0 else {})} for k in range(n + 1)]
    links = [{"id": f"L{k}", "start": f"J{k - 1}", "end": f"J{k}", "EI": 1.0} for k in range(1, n + 1)]
    res = solve({"joints": joints, "links": links, "loads": [{"joint": f"J{n}", "Fy": 2.0}],
                 "solver": {"tol": 1e-12, "time_limit": 60}})
    assert res.converged, res.message
    assert res.error_estimate is not None and res.error_estimate <= 1e-12
    x, y, _ = cantilever_tip(2.0, math.pi / 2)
    tip = res.joint(f"J{n}")
    assert abs(tip.x - x) < 1e-11 and abs(tip.y - y) < 1e-11, (tip, x, y)
