r"""Networks of strips: nodes, node kinds, strips, and the well-posedness count.

Layout: :mod:`rodnet.network.model` (the data model), :mod:`rodnet.network.kind` (the
node-kind protocol and registry), :mod:`rodnet.network.nodes` (the built-in kinds, one
module each) and :mod:`rodnet.network.laws` (angle laws of flexible joints). Every public
name is importable from ``rodnet.network``.

Data model (:mod:`rodnet.network.model`): a :class:`Network` of :class:`Node` s (a name,
a kind and the attached strip ends, :class:`Attach`) and :class:`Strip` s, validated on
construction and JSON round-trippable.

Node kinds (subclasses of :class:`NodeKind`) report their own scalar unknowns and
their number of conditions for ``n`` attached ends, produce their residual
block from the attached end data (:class:`EndData`), and own their JSON round trip
and their rule for the stability test. A node with ``n`` ends
carries ``7 n`` strip unknowns (half of each strip's 14, paper section 4) plus
its own; it is *well posed* when that equals its condition count.

* :class:`Clamped` ``(position, frame)``: ``7n`` conditions, no unknowns:
  ``X_j = position`` (3) and ``q_j = frame (x) about_d2(beta_j)`` (4) per end.
* :class:`FreeRigid` ``(force=None, moment=None)``: unknowns ``(psi, theta, phi)``,
  the 3-1-2 Euler angles of the node frame (eq. eulerparameter); ``7n+3``
  conditions: force balance (3), moment balance (3), position continuity
  ``X_j = X_1`` (``3(n-1)``), orientation ``q_j = q_node (x) about_d2(beta_j)`` (``4n``).
  With one end at ``beta = 0`` the Euler angles are that strip's frame.
* :class:`SlidingClamp` ``(axis, position, frame, force)``: ``7n`` conditions, no
  unknowns: the frame is fixed, the position only across ``axis``; an applied
  axial ``force`` (an ``Expr``) balances the strips' axial forces.
* :class:`RotationControl` ``(axis, reference, angle | torque)``: a free rigid node
  whose twist about ``axis`` is prescribed by ``angle`` (the work-conjugate moment
  ``torque`` one more unknown, the twist one more condition: ``7n+4``) or loaded by
  a prescribed ``torque`` (``7n+3``); for twisting a node by a continuation
  parameter and releasing it.
* :class:`PrescribedFrame` ``(axis, reference, angle)``: a node free to move whose frame
  is the reference turned about ``axis`` by ``angle``; own unknowns the holding moment
  ``(Mx, My, Mz)`` (``7n+3``).
* :class:`FrameSpring` ``(target, stiffness)``: a free rigid node tied to a fixed frame
  by a conservative rotational spring (``7n+3``); ``stiffness -> 0`` releases it.
* :class:`Pin` and :class:`Flexible` ``(groups, laws)`` (:class:`HingedJoint`): ends in
  groups that turn about the shared normal, freely or held by an :class:`AngleLaw`
  (``7n + G + 2`` conditions for ``G`` groups).

Sign conventions: see :mod:`rodnet.network.kind`.

A new kind is one :class:`NodeKind` subclass in one file, registered with
:func:`register_node_kind`; a network file loads the module that defines it through its
``"plugins"`` entry (:mod:`rodnet.scenes.from_file`).
"""

from rodnet.errors import NetworkError
from rodnet.network.kind import STRIP_END_UNKNOWNS, EndData, NodeKind, node_kind_from_json, node_kinds, \
    register_node_kind
from rodnet.network.laws import AngleLaw, register_angle_law
from rodnet.network.model import Attach, Network, Node, Strip
from rodnet.network.nodes import Clamped, Flexible, FrameSpring, FreeRigid, HingedJoint, Pin, PrescribedFrame, \
    RotationControl, SlidingClamp
from rodnet.rotations import roll_about, roll_gradient, twist_about, twist_gradient

__all__ = [
    "NetworkError",
    "Attach",
    "EndData",
    "NodeKind",
    "Clamped",
    "FreeRigid",
    "SlidingClamp",
    "RotationControl",
    "PrescribedFrame",
    "FrameSpring",
    "twist_about",
    "twist_gradient",
    "roll_about",
    "roll_gradient",
    "HingedJoint",
    "Pin",
    "Flexible",
    "AngleLaw",
    "register_angle_law",
    "Node",
    "Strip",
    "Network",
    "register_node_kind",
    "node_kind_from_json",
    "node_kinds",
    "STRIP_END_UNKNOWNS",
]
