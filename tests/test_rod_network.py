"""Network data model and the well-posedness count (rodnet.network); no integration."""

import json

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)

from rodnet.material import AspectRatio, Rigidities, rigidity_ratios, timoshenko_lambda  # noqa: E402
from rodnet.network import (  # noqa: E402
    Attach,
    Clamped,
    EndData,
    FreeRigid,
    Network,
    NetworkError,
    Node,
    NodeKind,
    Strip,
)
from rodnet.params import Expr, as_expr  # noqa: E402
from rodnet.scenes.bigon import bigon_network  # noqa: E402
from rodnet.shooting import Shooting  # noqa: E402

MAT = AspectRatio(2.0)


@pytest.mark.parametrize(
    "w_over_t, lam",
    [(1, 0.14058), (1.2, 0.16612), (1.5, 0.19576), (2, 0.22868), (4, 0.28081), (8, 0.30707), (20, 0.32283)],
)
def test_timoshenko_lambda(w_over_t, lam):
    assert round(timoshenko_lambda(w_over_t), 5) == lam
    a, b = rigidity_ratios(w_over_t)
    assert a == pytest.approx(1.33 / (6 * timoshenko_lambda(w_over_t)))
    assert b == pytest.approx(a * w_over_t**2)


def test_lambda_traceable_and_errors():
    lam = jax.jit(timoshenko_lambda)(jnp.float64(2.0))
    assert float(lam) == pytest.approx(timoshenko_lambda(2.0), abs=1e-15)
    assert float(jax.grad(lambda r: rigidity_ratios(r)[1])(jnp.float64(2.0))) > 0
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="w/t"):
            rigidity_ratios(bad)
    with pytest.raises(ValueError):
        rigidity_ratios(a=-1.0, b=2.0)
    assert rigidity_ratios(a=1.5, b=2.5) == (1.5, 2.5)
    with pytest.raises(ValueError):
        AspectRatio("w").check({"w": -2.0})


def test_expr():
    e = as_expr({"offset": 1.0, "coef": -0.5, "param": "gamma"})
    assert float(e({"gamma": jnp.float64(2.0)})) == 0.0
    assert as_expr("gamma").to_json() == "gamma" and as_expr(3).to_json() == 3.0
    assert Expr.from_json(e.to_json()) == e


def test_bigon_counts():
    net = bigon_network(MAT)
    assert net.counts() == [
        {"node": "A", "kind": "clamped", "ends": 2, "unknowns": 14, "conditions": 14},
        {"node": "B", "kind": "free_rigid", "ends": 2, "unknowns": 17, "conditions": 17},
    ]
    assert net.n_node_unknowns == 3 and net.node_unknown_names() == ("B.psi", "B.theta", "B.phi")
    for M in (1, 2, 4, 7):
        assert Shooting(net, M).n_unknowns == 2 * (13 * M + 1) + 3
    assert Shooting(net, 1).n_unknowns == 31


def test_general_rigid_node_counts():
    """A free rigid node with n strips: 7n+3 / 7n+3 (paper section 4)."""
    for n in range(1, 6):
        assert FreeRigid().n_unknowns(n) == FreeRigid().n_conditions(n) == 7 * n + 3
        assert Clamped().n_unknowns(n) == Clamped().n_conditions(n) == 7 * n


def _two_node(ends_a, ends_b, kind_b=FreeRigid(), strips=("1", "2")):
    return Network(
        (Node("A", Clamped(), ends_a), Node("B", kind_b, ends_b)),
        tuple(Strip(s, MAT) for s in strips),
    )


def test_refuses_two_zero_ends():
    with pytest.raises(NetworkError, match=r"strip '1' has 2 '0' ends .*'A' and 'B'"):
        _two_node((Attach("1", 0), Attach("2", 0)), (Attach("1", 0), Attach("2", 1)))


def test_refuses_strip_attached_at_one_end_only():
    with pytest.raises(NetworkError, match=r"strip '2' has no '1' end.*both ends"):
        _two_node((Attach("1", 0), Attach("2", 0)), (Attach("1", 1),))


def test_refuses_unattached_strip_unknown_strip_bad_end_empty_node():
    with pytest.raises(NetworkError, match="strip '3' is not attached"):
        _two_node((Attach("1", 0), Attach("2", 0)), (Attach("1", 1), Attach("2", 1)), strips=("1", "2", "3"))
    with pytest.raises(NetworkError, match="unknown strip 'x'"):
        _two_node((Attach("1", 0), Attach("x", 0)), (Attach("1", 1),), strips=("1",))
    with pytest.raises(NetworkError, match="0 or 1"):
        Attach("1", 2)
    with pytest.raises(NetworkError, match="no strips"):
        Network((Node("A", Clamped(), ()), Node("B", FreeRigid(), (Attach("1", 0), Attach("1", 1)))), (Strip("1", MAT),))
    with pytest.raises(NetworkError, match="unique"):
        _two_node((Attach("1", 0),), (Attach("1", 1),), strips=("1", "1"))


@dataclasses.dataclass(frozen=True)
class _Hinge(NodeKind):
    """An ill-posed kind: one extra unknown but no extra condition."""

    kind = "bad_hinge"

    @property
    def unknown_names(self):
        return ("psi", "theta", "phi", "hinge")

    def n_conditions(self, n_ends):
        return 7 * n_ends + 3

    def residual(self, ends, own, p):  # pragma: no cover
        raise AssertionError


def test_ill_posed_node_is_named_with_both_counts():
    with pytest.raises(NetworkError, match=r"node 'B' \(bad_hinge, 2 strip ends\) is ill posed: 18 unknowns .* 17 conditions"):
        _two_node((Attach("1", 0), Attach("2", 0)), (Attach("1", 1), Attach("2", 1)), kind_b=_Hinge())


def test_clamped_frame_must_be_unit():
    with pytest.raises(NetworkError, match="unit norm"):
        Clamped(frame=(1.0, 1.0, 0.0, 0.0))


def test_json_round_trip():
    net = Network(
        (
            Node("A", Clamped(position=(0.0, 1.0, 0.0)), (Attach("1", 0, Expr(coef=0.5, param="gamma")), Attach("2", 0))),
            Node("B", FreeRigid(force=(0.0, 0.0, "F")), (Attach("1", 1), Attach("2", 1, "gamma"))),
        ),
        (Strip("1", Rigidities("a", 2.0), 1.5, natural=(0.0, 0.1, 0.0)), Strip("2", AspectRatio("w_over_t"))),
        gravity="g",
    )
    obj = json.loads(json.dumps(net.to_json()))
    assert Network.from_json(obj).to_json() == net.to_json()


def test_node_balance_signs():
    """A '0' end acts on the node with +N, a '1' end with -N (and the same for moments)."""
    ends = EndData(
        x=jnp.zeros((2, 3)),
        q=jnp.tile(jnp.array([1.0, 0, 0, 0]), (2, 1)),
        force=jnp.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]),
        moment=jnp.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]),
        sign=jnp.array([1.0, -1.0]),
        angle=jnp.zeros(2),
    )
    r = FreeRigid().residual(ends, jnp.zeros(3), {})
    np.testing.assert_allclose(r[:3], 0.0)  # N(0) - N(1) = 0: a strip passing through
    np.testing.assert_allclose(r[3:6], [0.5, 0.0, 0.0])
    np.testing.assert_allclose(r[6:], 0.0)
