"""A Pinocchio model of the human arm: dynamics, shoulder torque and motion capture.

:class:`Arm` is example-robot-data's human model reduced to the right shoulder (three
rotations) and elbow flexion, personalised by an :class:`Anthropometry` (de Leva 1996).
:class:`ArmBatch` steps many arms at once in compiled code (the RL environment's physics).
:mod:`arm.mocap` estimates shoulder torque and fatigue from recorded joint positions.
"""

from arm import data, mocap, population
from arm._anthropometry import (
    DE_LEVA,
    THESIS_BODY_MASS,
    THESIS_LENGTHS,
    THESIS_SHOULDER_MVT,
    Anthropometry,
    Segment,
)
from arm._batch import ArmBatch
from arm._model import (
    ANATOMICAL_LIMITS,
    JOINT_LIMITS,
    JOINTS,
    Arm,
    ArmPositions,
    SegmentState,
    fingertip_distances,
    rebuild_arm,
    world_joint_moment,
)
from threecc import __version__ as __version__  # one distribution, one version

__all__ = [
    "ANATOMICAL_LIMITS",
    "DE_LEVA",
    "JOINTS",
    "JOINT_LIMITS",
    "THESIS_BODY_MASS",
    "THESIS_LENGTHS",
    "THESIS_SHOULDER_MVT",
    "Anthropometry",
    "Arm",
    "ArmBatch",
    "ArmPositions",
    "Segment",
    "SegmentState",
    "data",
    "fingertip_distances",
    "mocap",
    "population",
    "rebuild_arm",
    "world_joint_moment",
]
