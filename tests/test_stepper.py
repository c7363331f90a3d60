"""The continuation loop driven one step at a time, and the branch status as a value."""

import jax.numpy as jnp
import numpy as np
import pytest

import continuation as C


def pitchfork():
    """``F(x, lam) = lam x - x^3``: the branch x = 0 has a pitchfork at lam = 0."""
    return C.Problem(lambda u, p: jnp.array([p["lam"] * u[0] - u[0] ** 3]), 1,
                     {"lam": -1.0}, measures={"x": lambda u, p: u[0]})


def same_branch(a: C.Branch, b: C.Branch):
    assert len(a) == len(b)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.params["lam"], b.params["lam"])
    assert [(s.kind, s.label, s.index) for s in a.special] == [(s.kind, s.label, s.index) for s in b.special]
    assert a.status == b.status


def test_stepping_by_hand_gives_the_branch_trace_gives(tmp_path):
    prob = pitchfork()
    kw = dict(bounds=(-1.0, 4.0), ds=0.05, ds_max=0.2, tol=1e-12)
    traced = C.trace(prob, np.array([0.0]), "lam", **kw)
    assert traced.status == "complete" and traced.special[-1].info["reason"] == "bound"
    assert [s.label for s in traced.special] == ["B1", "END"] and abs(traced.special[0].params["lam"]) < 1e-8
    path = tmp_path / "b.h5"
    lengths = []
    with C.stepper(prob, np.array([0.0]), "lam", path=path, name="b", **kw) as st:
        assert isinstance(st, C.Stepper) and not st.done and len(st.branch) == 1
        assert st.status == C.BranchStatus.RUNNING
        while not st.done:
            status = st.step()
            lengths.append(len(st.branch))
        assert status is st.status and status.state == "complete" and status.reason is None
    same_branch(st.branch, traced)
    same_branch(C.load(path, "b"), traced)
    # one point of delay: each step writes at most the point before it and the special points between
    assert lengths == sorted(lengths) and len(lengths) >= len(traced) - 2
    assert st.step() is st.status  # stepping an ended branch changes nothing
    assert len(st.branch) == len(traced)


def test_a_failed_branch_says_why_as_a_value():
    # x = sqrt(1 - lam): the corrector fails where F stops being defined
    prob = C.Problem(lambda u, p: jnp.array([u[0] - jnp.sqrt(1.0 - p["lam"])]), 1, {"lam": 0.0})
    b = C.trace(prob, np.array([1.0]), "lam", bounds=(-1.0, 2.0), ds_min=1e-4)
    assert isinstance(b.status, C.BranchStatus)
    assert b.status.failed and b.status.done and b.status.state == "failed"
    assert b.status.reason.startswith("corrector did not converge at the minimum step")
    assert str(b.status) == "failed: " + b.status.reason


def test_a_start_outside_the_bounds_is_a_failed_stepper():
    prob = pitchfork()
    st = C.stepper(prob, np.array([0.0]), "lam", bounds=(0.0, 1.0))
    assert st.done and st.status.failed and "outside the bounds" in st.status.reason
    assert len(st.branch) == 0


def test_status_values_and_what_is_not_one():
    assert C.BranchStatus("complete") == C.BranchStatus.COMPLETE == "complete"
    assert not C.BranchStatus.RUNNING.done
    f = C.BranchStatus.failure("the start did not converge")
    assert f == "failed: the start did not converge" and f.failed and f.reason == "the start did not converge"
    assert C.BranchStatus(str(f)) == f and C.BranchStatus(str(f)).reason == f.reason
    for bad in ("done", "failed:", "failed: ", "", None, 3):
        with pytest.raises(C.StatusError, match="running', 'complete' or 'failed: <reason>'"):
            C.BranchStatus(bad)
    b = C.Branch("lam", ("lam",), (), 1)
    with pytest.raises(C.StatusError):
        b.status = "finished"
    assert issubclass(C.StatusError, C.EngineError) and issubclass(C.StatusError, ValueError)


def test_engine_errors_of_input_share_one_family():
    for cls in (C.ProblemError, C.StoreError, C.ContinuationError, C.LabelError, C.StatusError):
        assert issubclass(cls, C.EngineError)
    b = C.Branch("lam", ("lam",), (), 1, name="b")
    with pytest.raises(C.LabelError, match="has no special point 'B3'; it has: none") as err:
        b.find("B3")
    assert isinstance(err.value, KeyError) and str(err.value).startswith("branch 'b' has no special point")


def test_a_state_round_trips_with_its_chord_factors_and_without_them():
    # A checkpoint carries the LU on which the next step's chord updates are made; one written
    # before those arrays existed still rebuilds a state, whose next correction takes no chord.
    from continuation.detect import Tracer, state_from_arrays, state_to_arrays
    from continuation.options import ContinuationOptions

    prob = pitchfork()
    tr = Tracer(prob, "lam", {"lam": -1.0}, ContinuationOptions(tol=1e-12), None)
    e = np.array([0.0, 1.0])
    s = tr.evaluate(np.array([0.1, -1.0]), e, e)
    assert s.lu.shape == (2, 2) and s.pivots.shape == (2,)
    arrays = state_to_arrays(s, prob.measures)
    back = state_from_arrays(arrays, prob.measures)
    np.testing.assert_array_equal(back.lu, s.lu)
    np.testing.assert_array_equal(back.pivots, s.pivots)
    assert back.chord_iterations == s.chord_iterations
    old = state_from_arrays({k: v for k, v in arrays.items() if k not in ("lu", "pivots", "chord_iterations")},
                            prob.measures)
    assert old.lu is None and old.chord_iterations == 0
    # from either, the step to lam = -0.9 lands on the branch x = 0 (the chord only with the factors)
    z_pred = np.array([0.0, -0.9])
    with_chord = tr.evaluate(z_pred + np.array([1e-3, 0.0]), e, e, warm=back, chord=True)
    without = tr.evaluate(z_pred + np.array([1e-3, 0.0]), e, e, warm=old, chord=True)
    assert with_chord.chord_iterations > 0 and without.chord_iterations == 0
    assert abs(with_chord.z[0]) < 1e-12 and abs(without.z[0]) < 1e-12
