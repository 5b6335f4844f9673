"""The vector environments of ``omr/Tracking-v0`` and ``omr/ResidualTracking-v0``: N plants
(and N controllers) in one :class:`omr.EnvCore`, stepped in one call, in parallel over the
cores (rayon) and without the GIL, observations written into preallocated arrays.

``gymnasium.make_vec("omr/Tracking-v0", num_envs=N, vectorization_mode="vector_entry_point")``
gives one. Each sub-environment is the single environment of the same arguments
(:mod:`omr.envs.tracking` documents spaces, reward and ends). Autoreset follows Gymnasium's
next-step convention (``metadata["autoreset_mode"]``): the step after a sub-environment
terminated or truncated starts its new episode, ignoring that action, and returns the new
episode's first observation with reward 0 and both flags false; the new episode's seed is
drawn from the previous one's. ``reset(seed=s)`` seeds sub-environment ``i`` with ``s + i``
(a list seeds each; ``None`` draws from ``np_random``). Infos are empty dicts (the single
environment has the per-step details). ``copy=False`` returns the preallocated arrays
themselves, overwritten by the next call.
"""

from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from .._omr import EnvCore, Scenario
from .tracking import _SEED_MASK, _as_actions, _render_mode, _render_size


class TrackingVectorEnv(gym.vector.VectorEnv):
    """N sub-environments of ``omr/Tracking-v0`` stepped together in Rust."""

    metadata: Dict[str, Any] = {
        "render_modes": ["rgb_array"],
        "render_fps": 30,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }
    _controller: Optional[str] = None

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Union[str, Dict[str, Any], Scenario] = "paper-fig4",
        *,
        render_mode: Optional[str] = None,
        render_size: Tuple[int, int] = (640, 480),
        copy: bool = True,
        wheel_speeds: bool = False,
        position_weight: float = 100.0,
        heading_weight: float = 10.0,
        effort_weight: float = 0.01,
        max_position_error: float = 1.0,
        action_scale: Optional[Sequence[float]] = None,
        duration: Optional[float] = None,
        control_rate: Optional[float] = None,
    ) -> None:
        self.render_mode = _render_mode(render_mode, self.metadata["render_modes"])
        self._render_size = _render_size(render_size)
        if not isinstance(copy, bool):
            raise TypeError(f"copy: expected a bool, got {type(copy).__name__}")
        self.copy = copy
        self.core = EnvCore(
            scenario,
            num_envs=num_envs,
            controller=self._controller,
            wheel_speeds=wheel_speeds,
            position_weight=position_weight,
            heading_weight=heading_weight,
            effort_weight=effort_weight,
            max_position_error=max_position_error,
            action_scale=action_scale,
            duration=duration,
            control_rate=control_rate,
            record_path=self.render_mode is not None,
        )
        self.num_envs = self.core.num_envs
        self.control_dt = self.core.control_dt
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.control_dt}
        self.single_observation_space = spaces.Box(self.core.obs_low, self.core.obs_high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n, d = self.num_envs, self.core.obs_dim
        self._obs = np.zeros((n, d), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float64)
        self._terminations = np.zeros(n, dtype=bool)
        self._truncations = np.zeros(n, dtype=bool)

    def reset(
        self,
        *,
        seed: Optional[Union[int, List[Optional[int]]]] = None,
        options: Optional[Dict[str, Any]] = None,
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        n = self.num_envs
        if seed is None or isinstance(seed, (int, np.integer)):
            super().reset(seed=None if seed is None else int(seed))
            base = int(self.np_random.integers(0, 1 << 63)) if seed is None else int(seed)
            seeds = [(base + i) & _SEED_MASK for i in range(n)]
        else:
            seeds_given = list(seed)
            if len(seeds_given) != n:
                raise ValueError(f"seed: expected {n} seeds, got {len(seeds_given)}")
            super().reset(seed=seeds_given[0] if seeds_given[0] is not None else None)
            seeds = [
                int(self.np_random.integers(0, 1 << 63)) if s is None else int(s) & _SEED_MASK for s in seeds_given
            ]
        self.core.reset(seeds, self._obs)
        return self._out(self._obs), {}

    def step(self, actions: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        a = _as_actions(actions, "actions", (self.num_envs, 3))
        self.core.step(a, self._obs, self._rewards, self._terminations, self._truncations)
        return (
            self._out(self._obs),
            self._out(self._rewards),
            self._out(self._terminations),
            self._out(self._truncations),
            {},
        )

    def _out(self, a: np.ndarray) -> np.ndarray:
        return a.copy() if self.copy else a

    def render(self) -> Optional[Tuple[np.ndarray, ...]]:
        """Each sub-environment's path (omr-lab's path plot), uint8 (H, W, 3) each."""
        if self.render_mode != "rgb_array":
            return None
        w, h = self._render_size
        return tuple(self.core.render(i, w, h) for i in range(self.num_envs))


class ResidualTrackingVectorEnv(TrackingVectorEnv):
    """N sub-environments of ``omr/ResidualTracking-v0`` (N plants, N controllers)."""

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Union[str, Dict[str, Any], Scenario] = "paper-fig4",
        *,
        controller: str = "rbf",
        **kwargs: Any,
    ) -> None:
        if not isinstance(controller, str):
            raise TypeError(f"controller: expected a controller name (str), got {type(controller).__name__}")
        self._controller = controller
        super().__init__(num_envs, scenario, **kwargs)
