"""Gymnasium environments of omr (the optional extra: ``pip install "omr[gym]"``).

Importing this module registers, in Gymnasium's registry:

- ``omr/Tracking-v0`` (:class:`TrackingEnv`): the agent commands the body wrench.
- ``omr/ResidualTracking-v0`` (:class:`ResidualTrackingEnv`): omr's adaptive RBF controller
  runs and the agent's action is added to its wrench (residual learning).

>>> import gymnasium, omr.envs
>>> env = gymnasium.make("omr/Tracking-v0", scenario="paper-fig4", duration=1.0)
>>> vec = gymnasium.make_vec("omr/Tracking-v0", num_envs=8, vectorization_mode="vector_entry_point")

Gymnasium 1.x no longer loads the ``gymnasium.envs`` entry points that the package
declares (older Gymnasium did), so import ``omr.envs`` first, or name the module in the
id: ``gymnasium.make("omr.envs:omr/Tracking-v0")``.

The per-step work (physics at the scenario's rate for one control period, the reference,
the observation, the reward, the residual controller's step) is done in Rust by
:class:`omr.EnvCore` for N plants at once; the classes here are thin wrappers, and the
vector environment (:class:`TrackingVectorEnv`) steps its N plants in one call, in
parallel and without the GIL.
"""

try:
    import gymnasium as _gym
except ImportError as e:  # pragma: no cover - the extra is missing
    raise ImportError('omr.envs needs gymnasium: pip install "omr[gym]" (gymnasium>=1.0)') from e

from .tracking import ResidualTrackingEnv, TrackingEnv
from .vector import ResidualTrackingVectorEnv, TrackingVectorEnv

__all__ = [
    "TrackingEnv",
    "ResidualTrackingEnv",
    "TrackingVectorEnv",
    "ResidualTrackingVectorEnv",
    "register_envs",
]

IDS = ("omr/Tracking-v0", "omr/ResidualTracking-v0")


def register_envs() -> None:
    """Registers both environments (again: a second call changes nothing)."""
    entries = (
        ("omr/Tracking-v0", "omr.envs.tracking:TrackingEnv", "omr.envs.vector:TrackingVectorEnv"),
        (
            "omr/ResidualTracking-v0",
            "omr.envs.tracking:ResidualTrackingEnv",
            "omr.envs.vector:ResidualTrackingVectorEnv",
        ),
    )
    for env_id, entry_point, vector_entry_point in entries:
        if env_id not in _gym.registry:
            _gym.register(id=env_id, entry_point=entry_point, vector_entry_point=vector_entry_point)


register_envs()
