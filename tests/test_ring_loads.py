"""Applied node loads of the ring scene (``node_loads``): the same loads as the O-cell moment pairs
give the same residual; forces enter the force balance of their node."""

import math

import jax
import numpy as np
import pytest

from continuation.problem import as_param_dict
from rodnet.network import NetworkError
from rodnet.scenes.ring import ring


def test_node_loads_match_the_cell_moment_pairs():
    # cells IOIO: pairs +-L e_z across cells 2 and 4 -> node 1: +L, node 2: -L, node 3: +L (node 4 clamped)
    pairs = ring(4, 8.0, load_cells="IOIO")  # 4 cells keep the compile short
    nodes = ring(4, 8.0, node_loads=((1, (0, 0, 1.0), (0, 0, 0)), (2, (0, 0, -1.0), (0, 0, 0)),
                                     (3, (0, 0, 1.0), (0, 0, 0))))
    g = math.radians(30.0)
    u = np.asarray(pairs.start(g, "circle")) + 1e-3 * np.random.default_rng(0).standard_normal(pairs.problem.n_unknowns)
    p = as_param_dict(pairs.problem.param_values({"gamma": g, "load": 0.7}))
    r1, r2 = (np.asarray(jax.jit(s.problem.residual)(u, p)) for s in (pairs, nodes))
    np.testing.assert_allclose(r1, r2, rtol=0, atol=1e-13)


def test_a_node_force_enters_only_its_force_balance():
    free, pushed = ring(4, 8.0), ring(4, 8.0, node_loads=((2, (0, 0, 0), (0.3, -0.2, 0.5)),))
    g = math.radians(30.0)
    u = np.asarray(free.start(g, "circle")) + 1e-3 * np.random.default_rng(1).standard_normal(free.problem.n_unknowns)
    p = as_param_dict(pushed.problem.param_values({"gamma": g, "load": 2.0}))
    d = np.asarray(jax.jit(pushed.problem.residual)(u, p)) - np.asarray(jax.jit(free.problem.residual)(u, p))
    # three rows change, by load * (fx, fy, fz) (up to the sign convention of the balance)
    changed = np.flatnonzero(np.abs(d) > 1e-14)
    assert len(changed) == 3 and np.all(np.diff(changed) == 1)
    np.testing.assert_allclose(np.abs(d[changed]), 2.0 * np.array([0.3, 0.2, 0.5]), rtol=1e-14)


def test_node_loads_are_checked():
    from rodnet.scenes import scene_from_description

    loaded = ring(6, 8.0, node_loads=((2, (0, 0, 1), (0.5, 0, 0)),))
    # a stored branch's description rebuilds the same (cached) problem, loads included
    assert scene_from_description(loaded.problem.description).problem is loaded.problem
    with pytest.raises(NetworkError, match="free nodes 1..5"):
        ring(6, 8.0, node_loads=((6, (0, 0, 1), (0, 0, 0)),))
    with pytest.raises(NetworkError, match="3 finite components"):
        ring(6, 8.0, node_loads=((2, (0, 1), (0, 0, 0)),))


def test_s_cell_loads_of_mirror_images_are_mirror_images():
    from rodnet.scenes.ring_states import s_cell_loads

    def full(loads, n=6):  # z-moments per node 1..n, the clamp's share restored (they sum to zero)
        m = np.zeros(n + 1)
        for j, mom, force in loads:
            m[j] += mom[2]
            assert force == (0.0, 0.0, 0.0)
        m[n] = -m.sum()
        return m[1:]

    a, b = full(s_cell_loads("ISIIIO", 2, 6)), full(s_cell_loads("IOIIIS", 6, 2))
    # the mirror swapping cells 2 and 6 maps node j to node 7 - j (mod 6) and flips e_z moments
    mirrored = np.array([-a[(7 - j) % 6 - 1] for j in range(1, 7)])
    np.testing.assert_array_equal(mirrored, b)
    assert np.count_nonzero(b) == 3 and b.sum() == 0.0


def test_states_not_built_are_refused_by_name():
    from rodnet.scenes.ring_states import build_state

    for name in ("T2", "T3"):
        with pytest.raises(ValueError, match=f"{name} is a state of the 6-bigon ring, not of n = 5"):
            build_state(5, name, math.radians(60.0))
    with pytest.raises(ValueError, match="one S cell is built automatically, not 2"):
        build_state(6, "ISIISO", math.radians(60.0))
    with pytest.raises(ValueError, match="state of the 6-bigon ring"):
        build_state(4, "IIIIIO_1", math.radians(110.0))
