"""Table 1 of the paper: the 6-bigon ring's three-loop branch point against w/t (slow; run time: docs/findings/run-times.md)."""

import pytest

from rodnet.studies.ring import TABLE1_PAPER, three_loop_table

# Our converged values differ from the printed ones only at w/t = 8 (48.4704, printed 48.46;
# benchmarks/ring.py shows the refinement and an eigenvalue bisection on the exact three-loop state
# giving the same 48.4704). Elsewhere the printed digits are matched: |ours - printed| <= half a unit
# of the last printed digit (0.005 deg).
PRINTED_AGREES = (20.0, 16.0, 12.0, 4.0, 2.0, 1.75, 1.5, 1.0)


@pytest.mark.slow
def test_table1_critical_angles_by_double_branch_point_locus():
    rows = three_loop_table(with_overcurvature=False)
    got = {r["w_over_t"]: r["gamma_deg"] for r in rows}
    assert all(r["multiplicity"] == 2 for r in rows)
    for w in PRINTED_AGREES:
        assert abs(got[w] - TABLE1_PAPER[w][0]) <= 0.005 + 1e-9, (w, got[w])
    assert got[8.0] == pytest.approx(48.4704, abs=1e-4)
    # monotone: less anisotropy, a larger critical angle (the paper's conclusion)
    ws = sorted(got)
    assert all(got[a] > got[b] for a, b in zip(ws, ws[1:]))
