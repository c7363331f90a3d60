"""The built-in node kinds, one module each; importing this package registers them."""

from rodnet.network.nodes.clamped import Clamped
from rodnet.network.nodes.frame_spring import FrameSpring
from rodnet.network.nodes.free_rigid import FreeRigid
from rodnet.network.nodes.hinged import Flexible, HingedJoint, Pin
from rodnet.network.nodes.prescribed_frame import PrescribedFrame
from rodnet.network.nodes.rotation_control import RotationControl
from rodnet.network.nodes.sliding_clamp import SlidingClamp

__all__ = ["Clamped", "FreeRigid", "SlidingClamp", "RotationControl", "PrescribedFrame", "FrameSpring",
           "HingedJoint", "Pin", "Flexible"]
