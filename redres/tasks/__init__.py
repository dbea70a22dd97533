"""Task maps (:class:`Task`): positions, orientations, poses, postures, and stacks of them.

Import paths are those of the former single module: ``from redres.tasks import
FramePositionTask`` keeps working.
"""

from .base import ROW_KINDS, Task, skew
from .orientation import FrameOrientationTask, FramePoseTask, rotation_error
from .position import FramePositionTask, RelativePositionTask
from .posture import PostureTask
from .stack import StackLevel, TaskStack

__all__ = ["Task", "FramePositionTask", "RelativePositionTask", "FrameOrientationTask", "FramePoseTask",
           "PostureTask", "TaskStack", "StackLevel", "rotation_error", "skew", "ROW_KINDS"]
