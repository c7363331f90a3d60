"""The one-O 15-bigon ring's out-of-plane state found by deflation (benchmarks/fifteen_census.py).

The census at 155 deg (w/t = 8, M = 2, 8 steps) found, besides its two planar bases, one
out-of-plane one-O state (stored in benchmarks/results/fifteen_census_census_155.npz as
``state-3``). Traced in gamma it meets a branch point at 146.11 deg off the plane, the one
recorded on the out-of-plane branch from the planar single loop's branch point 174.4556 by an
independent computation (switching there, docs/findings/fifteen-ring.md, Table O1: "one branch
point off the plane (146.11, z_max 0.66)"), and no fold or branch point from there up to 165 deg,
across the paper's point 4 (155.4). About 4 min at load 7.
"""

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import continuation as C
from continuation.problem import as_param_dict
from rodnet.scenes.ring import cell_pattern, ring
from rodnet.study import DEFAULT_OPTIONS

STORED = Path(__file__).parents[1] / "benchmarks" / "results" / "fifteen_census_census_155.npz"
BP_OFF_PLANE_DEG = 146.11  # fifteen-ring.md, Table O1 (2 decimals printed)
BP_Z_MAX = 0.66


@pytest.mark.slow
def test_the_twisted_one_o_state_found_by_deflation_is_on_the_174_branch():
    scene = ring(15, 8.0)
    P = scene.problem
    g = math.radians(155.0)
    params = {"w_over_t": 8.0, "gamma": g}
    p = as_param_dict(P.param_values(params))
    u = np.load(STORED)["state-3"]
    assert float(np.max(np.abs(np.asarray(jax.jit(P.residual)(jnp.asarray(u), p))))) < 1e-10
    assert cell_pattern(scene, u, p) == "IIIIIIIIIIIIIIO"
    assert float(P.eval_measures(jnp.asarray(u), p)["z_max"]) > 0.1  # out of the plane
    b = C.trace(P, u, "gamma", params=params, bounds=(math.radians(140.0), math.radians(165.0)), direction=-1,
                name="twisted one-O", **DEFAULT_OPTIONS)
    specials = [s for s in b.special if s.kind in ("bp", "fold")]
    assert [s.kind for s in specials] == ["bp"], [(s.kind, math.degrees(s.params["gamma"])) for s in specials]
    bp = specials[0]
    assert math.degrees(bp.params["gamma"]) == pytest.approx(BP_OFF_PLANE_DEG, abs=0.01)
    assert float(b.measures["z_max"][bp.index]) == pytest.approx(BP_Z_MAX, abs=0.01)
    up = C.trace(P, u, "gamma", params=params, bounds=(math.radians(140.0), math.radians(165.0)), direction=1,
                 name="twisted one-O up", **DEFAULT_OPTIONS)
    assert up.status == "complete" and not [s for s in up.special if s.kind in ("bp", "fold")]
