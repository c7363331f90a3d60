"""Solutions at one parameter value reached through branch points (continuation.connected)."""

import itertools
import math

import jax.numpy as jnp
import numpy as np
import pytest

import continuation as C
from continuation.connected import connected_solutions


def two_pitchforks():
    """``F = (u1 (lam - u1^2), u2 (lam - 1 - u2^2))``: the trivial branch ``u = 0`` has pitchforks
    at ``lam = 0`` (``u1 = +-sqrt(lam)``) and ``lam = 1`` (``u2 = +-sqrt(lam - 1)``); at ``lam = 2``
    the nine solutions are ``u1 in {0, +-sqrt 2}``, ``u2 in {0, +-1}``. Each branch
    ``u1 = +-sqrt(lam)`` meets the ``u2`` pitchfork at ``lam = 1`` too (two levels of switching)."""
    def residual(u, p):
        lam = p["lam"]
        return jnp.array([u[0] * (lam - u[0] ** 2), u[1] * (lam - 1.0 - u[1] ** 2)])

    return C.Problem(residual, 2, {"lam": 2.0})


@pytest.fixture(scope="module")
def problem():
    return two_pitchforks()  # one problem for the module: its kernels compile once


ALL_AT_2 = np.array(list(itertools.product((0.0, math.sqrt(2.0), -math.sqrt(2.0)), (0.0, 1.0, -1.0))))
TRACE = dict(ds=0.05, ds_max=0.1, max_points=400)


def _matches(found, reference, tol=1e-9):
    """Indices of the reference rows matched by the found solutions (each found one matches one row)."""
    hits = []
    for u in found:
        d = np.max(np.abs(reference - u), axis=1)
        assert d.min() < tol, u
        hits.append(int(d.argmin()))
    return hits


def flip1(u):
    return np.asarray(u) * np.array([-1.0, 1.0])


def flip2(u):
    return np.asarray(u) * np.array([1.0, -1.0])


@pytest.mark.parametrize("depth, expected", [(0, 0), (1, 4), (2, 8)])
def test_every_solution_reached_through_branch_points_of_the_trivial_branch(problem, depth, expected):
    r = connected_solutions(problem, "lam", 2.0, [np.zeros(2)], bounds=(-0.5, 2.0), depth=depth, **TRACE)
    hits = _matches([s.u for s in r.solutions], ALL_AT_2)
    assert len(r.solutions) == expected and len(set(hits)) == expected and 0 not in hits
    if depth == 2:  # the solutions with both u1, u2 nonzero come from the second level
        for s in r.solutions:
            assert s.seed == 0 and len(s.switches) == (2 if np.all(np.abs(s.u) > 0.5) else 1), (s.u, s.switches)


def test_symmetric_halves_are_traced_once_and_images_are_one_solution(problem):
    """With the two sign flips as the group the nine solutions are four orbits; every pitchfork
    here breaks a flip, so one half of each is traced."""
    r = connected_solutions(problem, "lam", 2.0, [np.zeros(2)], bounds=(-0.5, 2.0), depth=2,
                            symmetries=(flip1, flip2), **TRACE)
    got = sorted(tuple(np.round(np.abs(s.u), 9)) for s in r.solutions)
    assert got == [(0.0, 1.0), (round(math.sqrt(2.0), 9), 0.0), (round(math.sqrt(2.0), 9), 1.0)]
    assert r.skipped_halves >= 3


def test_known_seed_on_a_traced_branch_is_not_traced_again_and_budget_is_kept(problem):
    seeds = [np.zeros(2), np.array([math.sqrt(2.0), 0.0])]
    r = connected_solutions(problem, "lam", 2.0, seeds, bounds=(-0.5, 2.0), depth=1, **TRACE)
    # the second seed is met on the branch switched from the first seed's lam = 0 pitchfork
    assert all(float(np.max(np.abs(s.u - seeds[1]))) > 1e-6 for s in r.solutions)
    small = connected_solutions(problem, "lam", 2.0, [np.zeros(2)], bounds=(-0.5, 2.0), depth=2, max_branches=2,
                                **TRACE)
    assert small.truncated and len(small.branches) == 2
    with pytest.raises(C.ProblemError, match="bounds"):
        connected_solutions(problem, "lam", 3.0, [np.zeros(2)], bounds=(-0.5, 2.0))


def test_a_closed_branch_ends_where_it_comes_back():
    """``F = u^2 + (lam - 1)^2 - 1``: the branch is the circle through ``u = +-1`` at ``lam* = 1``
    with folds at ``lam = 0`` and ``2``. Traced from ``u = 1`` it meets the other solution ``u = -1``
    and ends where it comes back to its start (its end reason says so), far below ``max_points``;
    with the flip ``u -> -u`` as the group it ends already at ``u = -1``, the image of its start."""
    problem = C.Problem(lambda u, p: jnp.array([u[0] ** 2 + (p["lam"] - 1.0) ** 2 - 1.0]), 1, {"lam": 1.0})
    for symmetries, crossings in (((), 1), ((lambda u: -np.asarray(u),), 0)):
        r = connected_solutions(problem, "lam", 1.0, [np.array([1.0])], bounds=(-1.0, 3.0), depth=0,
                                symmetries=symmetries, ds=0.05, ds_max=0.1, max_points=2000)
        assert len(r.solutions) == crossings
        if crossings:
            assert abs(float(r.solutions[0].u[0]) + 1.0) < 1e-9
        for b in r.branches:
            end = b.special[-1]
            assert end.kind == "end" and str(end.info.get("reason", "")).startswith("closed"), b.special
            assert len(b) < 200
