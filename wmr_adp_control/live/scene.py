"""
Foxglove scene messages of the robot and its reference (DESIGN 19): plain numbers in.

Built with the Foxglove SDK's message classes (``foxglove.messages``), which the SDK's typed
channels encode as protobuf. Poses are planar (z = 0) and their quaternions are passed through
as the ROS messages carry them (not renormalised), so what Foxglove shows is what was sent.
Times are integer nanoseconds; a negative time is sent as 0 (Foxglove times are unsigned).
"""
from __future__ import annotations

from typing import Iterable, Sequence, Tuple

from foxglove.messages import (FrameTransform, FrameTransforms, Pose, PoseInFrame, PosesInFrame,
                               Quaternion, Timestamp, Vector3)

from wmr_sim.timebase import NS_PER_S

__all__ = ['PlanarPose', 'timestamp', 'pose', 'frame_transforms', 'pose_in_frame',
           'poses_in_frame']

# (x [m], y [m], qx, qy, qz, qw): a position in the plane and an orientation quaternion.
PlanarPose = Tuple[float, float, float, float, float, float]


def timestamp(ns: int) -> Timestamp:
    """Return the Foxglove timestamp of ``ns`` nanoseconds (0 for a negative time)."""
    ns = max(0, int(ns))
    return Timestamp(ns // NS_PER_S, ns % NS_PER_S)


def pose(p: Sequence[float]) -> Pose:
    """
    Return the Foxglove pose of a :data:`PlanarPose`.

    Parameters
    ----------
    p : sequence of float
        ``(x, y, qx, qy, qz, qw)``: position [m] (z = 0) and orientation quaternion.

    """
    x, y, qx, qy, qz, qw = (float(v) for v in p)
    return Pose(position=Vector3(x=x, y=y, z=0.0),
                orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def frame_transforms(stamp_ns: int, parent: str, child: str, p: Sequence[float]
                     ) -> FrameTransforms:
    """
    Return the transform ``parent -> child`` whose child frame sits at pose ``p``.

    Parameters
    ----------
    stamp_ns : int
        Time of the transform [ns].
    parent, child : str
        Frame ids (the odometry's ``header.frame_id`` and ``child_frame_id``).
    p : sequence of float
        ``(x, y, qx, qy, qz, qw)`` of the child in the parent frame [m].

    """
    x, y, qx, qy, qz, qw = (float(v) for v in p)
    return FrameTransforms(transforms=[FrameTransform(
        timestamp=timestamp(stamp_ns), parent_frame_id=parent, child_frame_id=child,
        translation=Vector3(x=x, y=y, z=0.0), rotation=Quaternion(x=qx, y=qy, z=qz, w=qw))])


def pose_in_frame(stamp_ns: int, frame_id: str, p: Sequence[float]) -> PoseInFrame:
    """Return pose ``p`` (a :data:`PlanarPose`) in ``frame_id`` at ``stamp_ns`` [ns]."""
    return PoseInFrame(timestamp=timestamp(stamp_ns), frame_id=frame_id, pose=pose(p))


def poses_in_frame(stamp_ns: int, frame_id: str, poses: Iterable[Sequence[float]]
                   ) -> PosesInFrame:
    """Return the poses (:data:`PlanarPose` each) of a path in ``frame_id`` at ``stamp_ns``."""
    return PosesInFrame(timestamp=timestamp(stamp_ns), frame_id=frame_id,
                        poses=[pose(p) for p in poses])
