"""A dm_env task in the style of the dm_control suite (task.py); `hexarotor.envs.load` builds the environment."""

from hexarotor.envs.task import EpisodeDistribution, HexarotorPhysics, HexarotorTask, load

__all__ = ["EpisodeDistribution", "HexarotorPhysics", "HexarotorTask", "load"]
