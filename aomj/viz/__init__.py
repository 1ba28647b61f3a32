"""Rerun visualisation of MuJoCo models and trajectories.

``log_scene`` logs a model's geometry once; ``log_replay`` animates a (times, qpos, ctrl)
trajectory on the ``sim_time`` timeline. Both write to a caller-provided
``rr.RecordingStream``, never to rerun's global recording.
"""

from .replay import TIMELINE, log_replay
from .scene import OBSTACLE_RGBA, body_path, body_poses, log_scene

__all__ = ["OBSTACLE_RGBA", "TIMELINE", "body_path", "body_poses", "log_replay", "log_scene"]
