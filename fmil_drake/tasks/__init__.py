"""Tasks: what differs between the skills fmil-drake learns (paper Sec. 5.5).

One module per task: :mod:`.drawing` (the whiteboard, Sec. 5.1), :mod:`.cleaning` (surface
wiping, Fig. 10).  Each defines a :class:`~fmil_drake.tasks.base.Task`: its tool and fixture
models, the teacher's demonstration (motion and force), the direction the force layer
regulates, its success measures and plots, and its packaged scenario.  Everything else
(observer, Kalman filter, learning, controller, pipeline, verdict, trials) is shared and never
asks which task runs.  ``docs/TASKS.md`` shows how to add one.
"""

from .base import Task, TaskRun
from .registry import get_task, register_task, task_names

__all__ = ["Task", "TaskRun", "get_task", "register_task", "task_names"]
