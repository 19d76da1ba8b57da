"""Tasks: what the controllers drive to zero, one task type per module (docs/design.md §4).

Importing this package registers the shipped task types in :data:`TASK_TYPES`.
"""

from cdtsqp.tasks.base import TASK_TYPES, BuildContext, Task, task_type
from cdtsqp.tasks.frame import FrameTask, HandTask
from cdtsqp.tasks.joint import JointLimitCentering, PostureTask
from cdtsqp.tasks.manipulability import Manipulability
from cdtsqp.tasks.primitive import PrimitiveTask
from cdtsqp.tasks.target import Target
from cdtsqp.tasks.terms import TaskTerms

__all__ = ["TASK_TYPES", "BuildContext", "FrameTask", "HandTask", "JointLimitCentering", "Manipulability", "PostureTask",
           "PrimitiveTask", "Target", "Task", "TaskTerms", "task_type"]
