"""Reinforcement learning of mid-air pointing: a Gymnasium environment and a minimal PPO."""

import gymnasium as _gym

from rl._core import MODELS
from rl._render import record_episode, write_video
from rl._task import Schedule, Zone, iso_sequence, target_positions
from rl.env import PointingEnv
from rl.layout import Layout, read_layout
from rl.settings import PPOSettings
from rl.vector import MAX_EPISODE_STEPS, PointingVectorEnv, evaluation_kwargs
from threecc import __version__ as __version__  # one distribution, one version

# The entry points are strings, so that gym.make loads the module when it needs it.
if "rl/MidAirPointing-v0" not in _gym.registry:
    _gym.register(
        id="rl/MidAirPointing-v0",
        entry_point="rl.env:PointingEnv",
        vector_entry_point="rl.vector:PointingVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )

__all__ = [
    "MODELS",
    "Layout",
    "PPOSettings",
    "PointingEnv",
    "PointingVectorEnv",
    "Schedule",
    "Zone",
    "evaluation_kwargs",
    "iso_sequence",
    "read_layout",
    "record_episode",
    "target_positions",
    "write_video",
]

# PPO needs PyTorch: load it on first use, so that `import rl` stays light for the environment.
_PPO_NAMES = ("PPO", "load_policy")
__all__ += list(_PPO_NAMES)


def __getattr__(name):
    if name in _PPO_NAMES:
        from rl import policy, ppo

        return getattr(policy if name == "load_policy" else ppo, name)
    raise AttributeError(f"module 'rl' has no attribute {name!r}")
