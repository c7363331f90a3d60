"""Cell flips of a planar ring state as Newton guesses (rodnet.scenes.ring_flip)."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from continuation.deflation import DeflationOptions, deflated_newton
from rodnet.errors import SceneError
from rodnet.scenes.ring import cell_curvatures, cell_pattern, cell_turning, covering, ring
from rodnet.scenes.ring_flip import flip_cells, flip_guesses, flip_patterns, half_flip_cell, half_flip_guesses
from rodnet.scenes.ring_states import build_state
from rodnet.scenes.ring_symmetry import mirror

GAMMA = math.radians(60.0)


@pytest.fixture(scope="module")
def rig():
    scene = ring(6, 8.0)
    values = scene.problem.param_values({"gamma": GAMMA})
    return dict(scene=scene, values=values, p=dict(values), u=np.asarray(build_state(6, "IIIIII", GAMMA)))


def test_a_flip_and_a_half_flip_undo_themselves(rig):
    scene, u = rig["scene"], rig["u"]
    assert np.max(np.abs(flip_cells(scene, flip_cells(scene, u, [1, 3]), [3, 1]) - u)) < 1e-14
    twice = half_flip_cell(scene, half_flip_cell(scene, u, 2, 2), 2, 2)
    assert np.max(np.abs(twice - u)) < 1e-14
    # the first half's reflection moves the cell's first node (the start of its strips) off the
    # chord, so a second one reflects across another plane; the second half is untouched
    sh = scene.shooting
    Y0, Y1 = (np.asarray(sh.unpack(jnp.asarray(v))[0]) for v in (u, half_flip_cell(scene, u, 2, 1)))
    np.testing.assert_array_equal(Y0[4:6, 1:], Y1[4:6, 1:])
    assert np.linalg.norm(Y1[4, 0, 10:13] - Y0[4, 0, 10:13]) > 0.01
    # cells other than the flipped ones are untouched, bit for bit
    Y0, Y1 = (np.asarray(sh.unpack(jnp.asarray(v))[0]) for v in (u, flip_cells(scene, u, [4])))
    np.testing.assert_array_equal(np.delete(Y0, [8, 9], axis=0), np.delete(Y1, [8, 9], axis=0))
    assert np.max(np.abs(Y0[8:10] - Y1[8:10])) > 0.1


def test_the_flipped_cells_read_outward_and_a_half_flip_reads_as_an_s(rig):
    scene, u, p = rig["scene"], rig["u"], rig["p"]
    assert cell_pattern(scene, u, p) == "IIIIII"
    assert cell_pattern(scene, flip_cells(scene, u, [2, 5]), p) == "IIOIIO"
    for half in (1, 2):
        k25, _, k75 = cell_curvatures(scene, half_flip_cell(scene, u, 1, half), p)[1]
        assert k25 * k75 < 0, (half, k25, k75)


def test_the_guess_lists_cover_every_pattern_at_every_position(rig):
    scene, u, p = rig["scene"], rig["u"], rig["p"]
    patterns = flip_patterns(6)
    # binary bracelets of length 6: 13, less the all-I one
    assert len(patterns) == 12 and patterns[0] == "IIIIIO" and patterns[-1] == "OOOOOO"
    guesses = flip_guesses(scene, u)
    assert len(guesses) == 72 and guesses[1][0] == "flip IIIIIO @1"
    assert cell_pattern(scene, guesses[1][1], p) == "IIIIOI"
    assert [label for label, _ in half_flip_guesses(scene, u)][:3] == ["half flip 0/1", "half flip 0/2", "half flip 1/1"]


def test_bad_cells_halves_and_non_planar_states_are_refused(rig):
    scene, u = rig["scene"], rig["u"]
    with pytest.raises(SceneError, match=r"cells \[6\] do not exist; the 6-cell ring has cells 0..5"):
        flip_cells(scene, u, [6])
    with pytest.raises(SceneError, match="half must be 1"):
        half_flip_cell(scene, u, 0, 3)
    sh = scene.shooting
    Y, mu, nodes = (np.array(a) for a in sh.unpack(jnp.asarray(u)))
    Y[4, 0, 12] = 0.2  # node 2 lifted out of the plane
    lifted = np.asarray(sh.pack(jnp.asarray(Y), jnp.asarray(mu), jnp.asarray(nodes)))
    with pytest.raises(SceneError, match=r"needs a planar ring state .* \|z\| up to 0.2"):
        flip_cells(scene, lifted, [0])
    with pytest.raises(SceneError, match="ring scene"):
        from rodnet.scenes.bigon import bigon
        flip_cells(bigon(2.0), np.zeros(bigon(2.0).problem.n_unknowns), [0])


def test_newton_closes_the_kinks_of_a_one_cell_flip_into_the_IIIIIO_state(rig):
    """From the all-I state with its last cell flipped, plain Newton with steps cut to RMS 0.3
    (nothing deflated) converges to a planar, mirror-symmetric equilibrium reading IIIIIO (the
    slow census test compares it with build_state's IIIIIO to 1e-8)."""
    scene, u, p, values = rig["scene"], rig["u"], rig["p"], rig["values"]
    guess = flip_cells(scene, u, [5])
    solve = deflated_newton(scene.problem, guess, {"gamma": GAMMA},
                            options=DeflationOptions(tol=1e-10, max_iterations=80, max_step=0.3))
    assert solve.converged and solve.reason == "new solution", solve.reason
    v = np.asarray(solve.u)
    assert cell_pattern(scene, v, p) == "IIIIIO"
    measures = scene.problem.eval_measures(jnp.asarray(v), scene.problem.inputs(values))
    assert float(measures["z_max"]) < 1e-8
    assert np.sqrt(np.mean((mirror(scene)(v) - v) ** 2)) < 1e-8
    # the guess was not the solution: Newton moved it by an O(1) distance
    assert np.sqrt(np.mean((v - guess) ** 2)) > 0.05


def test_cells_turn_by_two_pi_over_n_on_the_ring_and_three_times_that_on_the_three_loop(rig):
    """The C_6-symmetric states: every cell turns by exactly 2 pi k / 6 (k = 1, 3) in the plane;
    a flipped cell of the all-I state turns the other way (about -60 deg, less its kinks)."""
    scene, u, p = rig["scene"], rig["u"], rig["p"]
    np.testing.assert_allclose(cell_turning(scene, u, p), np.full(6, math.pi / 3), atol=1e-9)
    three = np.asarray(scene.start(GAMMA, "three-loop"))
    np.testing.assert_allclose(cell_turning(scene, three, p), np.full(6, math.pi), atol=1e-9)
    assert covering(scene, u, p) == 1 and covering(scene, three, p) == 3
    turned = cell_turning(scene, flip_cells(scene, u, [2]), p)
    assert turned[2] < -0.5 and np.allclose(np.delete(turned, 2), math.pi / 3, atol=1e-9)
