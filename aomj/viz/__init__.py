"""Rerun visualisation of MuJoCo models, trajectories and planning runs.

``log_scene`` logs a model's geometry once; ``log_replay`` animates a (times, qpos, ctrl)
trajectory on the ``sim_time`` timeline; ``PlanRecorder`` records a planning run (tree, best
paths, cost plots) from aomj's planner events; ``Recording`` is a private stream that goes to
an ``.rrd`` (written atomically), viewers or standard output; ``record_replay`` logs a
replayed trajectory. All write to a caller-provided ``rr.RecordingStream``, never to rerun's
global recording. (``aomj.viz.mjviewer`` plays a replay in MuJoCo's own viewer instead.)
"""

from .recorder import PlanRecorder, record_replay
from .recording import Recording
from .replay import TIMELINE, log_replay
from .scene import LABEL_RGBA, OBSTACLE_RGBA, body_path, body_poses, log_scene

__all__ = ["LABEL_RGBA", "OBSTACLE_RGBA", "TIMELINE", "PlanRecorder", "Recording", "body_path", "body_poses",
           "log_replay", "log_scene", "record_replay"]
