"""Census of the 6-bigon ring at w/t = 8, gamma = 60 deg by deflation and continuation (rodnet.studies.census)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from continuation.deflation import orbit
from continuation.newton import newton
from rodnet.scenes.ring_states import build_state
from rodnet.scenes.ring_symmetry import canonical_cells, mirror, ring_symmetries, rotate_cells
from rodnet.studies.census import census

GAMMA = math.radians(60.0)


@pytest.fixture(scope="module")
def result():
    # the defaults: the rounds, the flip stage, 13 traces in the continuation stage (the 9 states of
    # the rounds and the two pitchforks of simple kernel they meet first); its time is in
    # docs/findings/2026-12-22-ring-census.md
    return census(6, 8.0, GAMMA)


def _polish(problem, u, values):
    r = newton(problem, u, values, tol=1e-13, max_iter=20)
    assert bool(r.converged)
    return np.asarray(r.u)


def matching_states(scene, params, states, reference, tol=1e-8):
    """Indices of the ``states`` (``[(u, ...)]``) equal to ``reference`` up to the deflated symmetries:
    max abs difference below ``tol`` between the Newton-polished (1e-13) state and an image of the
    polished reference."""
    problem = scene.problem
    values = problem.param_values(params)
    images = orbit(_polish(problem, reference, values), ring_symmetries(scene))
    return [k for k, (u, _) in enumerate(states)
            if min(float(np.max(np.abs(_polish(problem, u, values) - w))) for w in images) < tol]


@pytest.mark.slow
@pytest.mark.parametrize("name, how", [("IIIIII", "guess"), ("three-loop", "guess"),
                                       ("IIIIIO", "deflation from IIIIII flip"), ("IOIIIO", "deflation from IIIIII flip"),
                                       ("IIOIIO", "deflation from IIIIII flip"), ("IOIOIO", "deflation from IIIIII flip"),
                                       ("IOOIOO", "deflation from IIIIII flip"), ("ISIIIO", "deflation from state-")])
def test_census_finds_the_paper_state_built_by_build_state(result, name, how):
    """IIIIII and the three-loop are the guesses; the states with O cells are reached by the
    flip stage from the all-I state's cell flips, ISIIIO from a half flip of a stable state
    the flips found (build_state reaches each by its load homotopy: an independent construction)."""
    matches = matching_states(result.scene, result.params, result.states, build_state(6, name, GAMMA))
    assert len(matches) == 1, [s.name for _, s in result.states]
    state = result.states[matches[0]][1]
    assert state.name == (name if name == "three-loop" else canonical_cells(name))
    assert state.covering == (3 if name == "three-loop" else 1)
    assert state.in_paper and state.index == 0
    assert result.found_by[matches[0]].startswith(how), result.found_by[matches[0]]
    if name == "ISIIIO":
        assert "half flip" in result.found_by[matches[0]]


@pytest.mark.slow
def test_the_continuation_stage_switches_at_the_pitchfork_that_leads_to_IIIIIO(result):
    """IIIIIO's branch (IIIIIO itself is known from the flip stage by then) is met through the
    index-1 IIIIII state's pitchfork, located at 16.3908 deg in the
    exploration of docs/findings/2026-12-22-ring-census.md (600-point traces, 300 here); every trace
    of the stage ended inside its bounds, at a bound, or where it closed, none failed."""
    stage = result.connected
    assert any(abs(math.degrees(lam) - 16.3908) < 1e-3 for _, _, lam in stage.switched), stage.switched
    assert not any(b.status.failed for b in stage.branches), [(b.name, b.status) for b in stage.branches]


@pytest.mark.slow
def test_every_found_state_is_an_equilibrium_and_so_are_its_images(result):
    scene = result.scene
    problem = scene.problem
    F = jax.jit(problem.residual)
    p = problem.inputs(problem.param_values(result.params))
    assert len(result.states) >= 3  # more than the two guesses' states
    reflect = mirror(scene)
    values = problem.param_values(result.params)
    n, sh = 6, scene.shooting
    # node n-1 of the rotated ring is the old clamp: its force and moment balance (6 rows) is the
    # clamp's reaction, zero for the exact ODE but not enforced by any row, so it holds only to the
    # integration error (the body-frame Runge-Kutta flow does not keep the Cartesian force exactly)
    balance = 13 * sh.K * (sh.M - 1) + 31 * (n - 2) + np.arange(6)
    others = np.setdiff1d(np.arange(problem.n_unknowns), balance)
    for u, state in result.states:
        assert float(np.max(np.abs(np.asarray(F(jnp.asarray(u), p))))) <= 1e-10, state.name
        u = _polish(problem, u, values)
        assert float(np.max(np.abs(np.asarray(F(jnp.asarray(reflect(u)), p))))) < 1e-9, state.name
        f_rot = np.abs(np.asarray(F(jnp.asarray(rotate_cells(scene, u)), p)))
        # the other rows: 5.3e-9 measured on IIIIOS twisted (index 5), whose balance rows are 4.4e-7
        assert float(np.max(f_rot[others])) < 1e-7, state.name
        assert float(np.max(f_rot[balance])) < 1e-4, state.name
    # distinct up to the deflated symmetries
    gens = ring_symmetries(scene)
    sols = [u for u, _ in result.states]
    for i, u in enumerate(sols):
        images = orbit(u, gens)
        for v in sols[i + 1:]:
            assert min(float(np.sqrt(np.mean((v - w) ** 2))) for w in images) > 1e-6
    s = result.summary()
    assert s["newton_solves"] == len(result.search.solves) and s["states"] == len(result.states)
    assert len(result.table().splitlines()) == len(result.states) + 1


def test_census_refuses_empty_or_misshapen_bases():
    """``bases`` replaces the default guesses; an empty list or a vector of the wrong size is refused
    before any solve."""
    from continuation.problem import ProblemError

    with pytest.raises(ValueError, match="bases is empty"):
        census(6, 8.0, GAMMA, bases=[])
    with pytest.raises(ProblemError, match="base 'x' has shape \\(3,\\)"):
        census(6, 8.0, GAMMA, bases=[("x", np.zeros(3))])
