"""The free ring's mirror and cell rotation as maps on the shooting unknowns (rodnet.scenes.ring_symmetry)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from continuation.newton import newton
from rodnet.scenes.ring import ring
from rodnet.scenes.ring_symmetry import canonical_cells, mirror, mirror_permutation, mirror_signs, rotate_cells


@pytest.fixture(scope="module")
def rig():
    scene = ring(6, 8.0)
    problem = scene.problem
    residual = jax.jit(problem.residual)
    g2, g60 = math.radians(2.0), math.radians(60.0)
    v2 = problem.param_values({"gamma": g2})
    circle = newton(problem, scene.start(g2, "circle"), v2, tol=1e-12, max_iter=40)
    assert bool(circle.converged)
    return dict(scene=scene, F=residual, p2=problem.inputs(v2), p60=problem.inputs(problem.param_values({"gamma": g60})),
                circle=np.asarray(circle.u), three=np.asarray(scene.start(g60, "three-loop")))


def _fmax(rig, u, p):
    return float(np.max(np.abs(np.asarray(rig["F"](jnp.asarray(u), p)))))


def test_mirror_is_an_involution_fixing_the_planar_ring_and_mapping_solutions_to_solutions(rig):
    scene, u, u3 = rig["scene"], rig["circle"], rig["three"]
    S = mirror(scene)
    rng = np.random.default_rng(1)
    v = u + 0.1 * rng.standard_normal(u.size)
    np.testing.assert_array_equal(S(S(v)), v)
    # the all-I ring near the circle: nodes in z = 0, each cell symmetric about it
    assert np.max(np.abs(S(u) - u)) < 1e-10
    assert _fmax(rig, S(u3), rig["p60"]) < 1e-12
    signs, perm = mirror_signs(scene), mirror_permutation(scene)
    assert set(np.unique(signs)) == {-1.0, 1.0} and sorted(perm) == list(range(u.size))


def test_mirror_is_equivariant_F_of_Su_is_a_fixed_linear_map_of_F_of_u(rig):
    """F(S v) = T F(v) for every v near the circle, with one T: fitted by least squares on
    random v, checked on fresh ones; on the continuity rows T is the strip swap with the
    state signs (a signed permutation, checked entrywise)."""
    scene, u, F, p = rig["scene"], rig["circle"], rig["F"], rig["p2"]
    S = mirror(scene)
    sh = scene.shooting
    n = u.size
    rng = np.random.default_rng(2)
    Fb = jax.jit(jax.vmap(lambda w: F(w, p)))
    V = u + 1e-2 * rng.standard_normal((n + 80, n))
    A = np.asarray(Fb(jnp.asarray(V)))
    B = np.asarray(Fb(jnp.asarray(np.stack([S(v) for v in V]))))
    T, *_ = np.linalg.lstsq(A[: n + 40], B[: n + 40], rcond=None)
    err = np.max(np.abs(A[n + 40:] @ T - B[n + 40:]))
    assert err < 1e-9 * max(1.0, np.max(np.abs(B)))
    # continuity rows (K, M-1, 13): strip 2i-1 <-> 2i, state signs as for the unknowns
    nc = 13 * sh.K * (sh.M - 1)
    rows = np.arange(nc).reshape(sh.K, sh.M - 1, 13)[np.arange(sh.K).reshape(-1, 2)[:, ::-1].reshape(-1)].reshape(-1)
    state_signs = mirror_signs(scene)[:13]
    signs_cont = np.tile(state_signs, sh.K * (sh.M - 1))
    np.testing.assert_allclose(B[:, :nc], signs_cont * A[:, rows], rtol=0, atol=1e-12)


def test_cell_rotation_fixes_the_rotation_symmetric_states(rig):
    """(Non-symmetric states: their images are checked to be solutions in tests/test_ring_census.py.)"""
    scene, u, u3 = rig["scene"], rig["circle"], rig["three"]
    for w, p in ((u, rig["p2"]), (u3, rig["p60"])):
        r = rotate_cells(scene, w)
        assert _fmax(rig, r, p) < 1e-12
        assert np.max(np.abs(r - w)) < 1e-10  # both states are C_6-symmetric


def test_canonical_cells_identifies_rotations_and_reversals():
    assert canonical_cells("IOIIIO") == canonical_cells("IIIOIO") == canonical_cells("OIIIOI")
    assert canonical_cells("IIIIIO") == "IIIIIO" == canonical_cells("OIIIII")
    assert canonical_cells("ISIIIO") == canonical_cells("OIIISI")  # reversal
    assert canonical_cells("IIOIIO") != canonical_cells("IIIOIO")
