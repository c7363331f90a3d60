"""The overcurvature ``N_b alpha / 180 deg`` at the paper's points (slow: each needs the
isolated bigon's planar and buckled branches, Table 1's rows also the ring's branch point).

References: the finest setting of the refinement in docs/findings/2026-12-22-overcurvature.md
(bigon M8/S32; ring M4/S16), reproduced by ``python benchmarks/overcurvature.py``. Over
M2/S8 .. M8/S32 the values spread by at most 3e-10, so the tests, which run at the coarse
setting M2/S8, compare with them to 1e-8.
"""

import math

import pytest

from rodnet.overcurvature import overcurvature
from rodnet.scenes.ring import ring
from rodnet.studies.ring import TABLE1_PAPER, three_loop_pitchfork

TOL = 1e-8

# w/t: converged overcurvature at the three-loop double branch point "0" of the 6-ring
TABLE1_CONVERGED = {2.0: 1.139858799, 1.75: 0.883551332, 8.0: 1.542743748, 4.0: 1.512316560}


@pytest.mark.slow
def test_undercurved_six_ring_at_60_deg():
    """Fig. bigonmodel(g): the 6-ring at 60 deg, w/t = 8; the paper: ~ 1.74."""
    oc = overcurvature(6, math.radians(60.0), 8.0, segments=2, steps=8)
    assert oc == pytest.approx(1.734583222, abs=TOL)
    assert abs(oc - 1.74) <= 0.01  # within one unit of the printed last digit
    assert oc > 1.0  # undercurved: the open chain covers more than one loop


@pytest.mark.slow
def test_fifteen_ring_overcurvature_at_1plus():
    """The 15-ring's 1+ (43.5521199 deg, docs/findings/fifteen-refinement.md); the paper: 3.63."""
    oc = overcurvature(15, math.radians(43.5521199), 8.0, segments=2, steps=8)
    assert oc == pytest.approx(3.632968239, abs=TOL)
    assert abs(oc - 3.63) <= 0.01


@pytest.mark.slow
@pytest.mark.parametrize("w_over_t", sorted(TABLE1_CONVERGED))
def test_table1_overcurvature_at_the_three_loop_branch_point(w_over_t):
    """Table 1: the branch point located on the three-loop branch at w/t, then alpha there.

    The converged values differ from the printed ones (1.1397, 0.8834, 1.5425, 1.5122) by
    1.2e-4 .. 2.4e-4, more than one unit of the printed last digit."""
    g_paper, oc_paper = TABLE1_PAPER[w_over_t]
    scene = ring(6, w_over_t, segments=2, steps=8)
    _, bp = three_loop_pitchfork(scene, w_over_t=w_over_t, window_deg=(g_paper - 3.0, g_paper + 3.0),
                                 options={"locate_tol": 1e-12})
    assert bp.multiplicity == 2
    oc = overcurvature(6, bp.params["gamma"], w_over_t, segments=2, steps=8)
    assert oc == pytest.approx(TABLE1_CONVERGED[w_over_t], abs=TOL)
    assert abs(oc - oc_paper) > 1e-4  # the print is off beyond its last digit
