"""``omr/Tracking-v0`` and ``omr/ResidualTracking-v0``: one plant, a ``gymnasium.Env``.

One step is one control period of the scenario (``env.unwrapped.control_dt``; 1 ms for the
built-in scenarios, or set ``control_rate``): the action gives a body wrench held over the
period's physics steps and allocated to the wheels by omr-core's allocation, which scales it
down (keeping its direction) where a wheel would exceed the motors' torque limit.

**Action** ``a`` in [-1, 1]^3 (float32; entries beyond are clipped): the body wrench
``a * action_scale`` ``[Fx, Fy, Mz]`` (N, N, N m). For ``Tracking-v0`` the default
``action_scale`` is ``wrench_limit``, the largest wrench along each body axis alone that the
wheels deliver; for ``ResidualTracking-v0`` it is a tenth of it, added to the controller's.

**Observation** (float32, clipped to the Box; the measured pose's body frame):

====== ============================================================= ===================
index  what                                                          units
====== ============================================================= ===================
0-2    tracking error ``R(phi)^T (q_d - q)``, heading error wrapped    m, m, rad
3-5    body velocity                                                  m/s, m/s, rad/s
6-8    reference velocity ``dq_d`` in the body frame                  m/s, m/s, rad/s
9-11   reference acceleration ``ddq_d`` in the body frame             m/s^2, m/s^2, rad/s^2
12-    wheel speeds (``wheel_speeds=True``), one per wheel             rad/s
====== ============================================================= ===================

Bounds: ``max_position_error`` and pi for the error, (10, 10, 20) for the velocities,
(100, 100, 200) for the accelerations, 1e4 rad/s for the wheel speeds. A non-finite
measurement (a scenario's injected NaN frame) reads as 0.

**Reward** from the true state after the step: ``-(position_weight * (ex^2 + ey^2) +
heading_weight * eh^2 + effort_weight * |a|^2)`` with the clipped action ``a``; ``info["costs"]``
has the three terms. With the scenario's perfect sensors (no noise or delay: every built-in
scenario but ``wheel-fault``'s NaN frames) the observation's error is the true one.

**Terminated** (divergence): the true position error beyond ``max_position_error`` (m), a body
velocity component beyond (10 m/s, 10 m/s, 20 rad/s), a non-finite state, or a physics step
the plant refused; ``info["diverged"]`` says which. **Truncated**: the scenario's duration
(or ``duration``) reached.

**Seeds**: ``reset(seed=s)`` runs the scenario with disturbance and noise seed ``s`` (as
``omr.simulate(scenario, seed=s)``; seeds beyond 2**64 are taken modulo 2**64), bit for bit
the same each time; ``reset()`` draws the seed from ``self.np_random``.

A step after the episode ended starts a new one (the vector environment's autoreset);
call ``reset()`` instead.

**Info**: see ``omr.EnvCore.info`` (true pose, error, commanded and applied wrench, costs; the
controller's terms for the residual environment).
"""

from typing import Any, Dict, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .._omr import EnvCore, Scenario

_SEED_MASK = (1 << 64) - 1


def _render_size(render_size: Any) -> Tuple[int, int]:
    try:
        w, h = render_size
    except (TypeError, ValueError):
        raise TypeError(f"render_size: expected (width, height), got {render_size!r}") from None
    for v in (w, h):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise TypeError(f"render_size: expected two ints, got {render_size!r}")
        if not 200 <= int(v) <= 8000:
            raise ValueError(f"render_size: each must be 200 to 8000 px, got {render_size!r}")
    return int(w), int(h)


def _as_actions(value: Any, name: str, shape: Tuple[int, ...]) -> np.ndarray:
    """`value` as a float64 array of `shape`, every entry finite; refusals name `name`."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{name}: expected real numbers of shape {shape}, got {type(value).__name__} ({e})") from None
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: must be finite, got {a}")
    return a


def _render_mode(render_mode: Optional[str], modes: Sequence[str]) -> Optional[str]:
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode: expected None or one of {list(modes)}, got {render_mode!r}")
    return render_mode


class TrackingEnv(gym.Env[np.ndarray, np.ndarray]):
    """``omr/Tracking-v0``: track the scenario's reference by commanding the body wrench.

    Keyword arguments: ``scenario`` (a built-in name, TOML text, a dict or ``omr.Scenario``),
    ``render_mode`` (None or ``"rgb_array"``), ``render_size`` ((width, height) px),
    ``wheel_speeds`` (add the wheel speeds to the observation), the reward's weights
    ``position_weight`` (1/m^2), ``heading_weight`` (1/rad^2), ``effort_weight``,
    ``max_position_error`` (m), ``action_scale`` ((3,) N, N, N m per unit action),
    ``duration`` (s, default the scenario's) and ``control_rate`` (Hz, default the
    scenario's). A bad value raises ``ValueError`` or ``TypeError`` naming the argument.
    """

    metadata: Dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}
    _controller: Optional[str] = None

    def __init__(
        self,
        scenario: Union[str, Dict[str, Any], Scenario] = "paper-fig4",
        *,
        render_mode: Optional[str] = None,
        render_size: Tuple[int, int] = (640, 480),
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
        self.core = EnvCore(
            scenario,
            num_envs=1,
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
        self.control_dt = self.core.control_dt
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.control_dt}
        self.observation_space = spaces.Box(self.core.obs_low, self.core.obs_high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        d = self.core.obs_dim
        self._obs = np.zeros((1, d), dtype=np.float32)
        self._reward = np.zeros(1, dtype=np.float64)
        self._terminated = np.zeros(1, dtype=bool)
        self._truncated = np.zeros(1, dtype=bool)

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None:
            plant_seed = int(self.np_random.integers(0, 1 << 63))
        else:
            plant_seed = int(seed) & _SEED_MASK
        self.core.reset([plant_seed], self._obs)
        return self._obs[0].copy(), self.core.info(0)

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        a = _as_actions(action, "action", (3,))
        self.core.step(a.reshape(1, 3), self._obs, self._reward, self._terminated, self._truncated)
        return (
            self._obs[0].copy(),
            float(self._reward[0]),
            bool(self._terminated[0]),
            bool(self._truncated[0]),
            self.core.info(0),
        )

    def render(self) -> Optional[np.ndarray]:  # type: ignore[override]
        """The robot's path and the reference's so far (omr-lab's path plot), uint8 (H, W, 3)."""
        if self.render_mode != "rgb_array":
            return None
        w, h = self._render_size
        return self.core.render(0, w, h)

    @property
    def wrench_limit(self) -> np.ndarray:
        """The largest wrench along each body axis alone the wheels deliver, N, N, N m."""
        return self.core.wrench_limit

    @property
    def max_steps(self) -> int:
        """Steps in an episode."""
        return self.core.max_steps


class ResidualTrackingEnv(TrackingEnv):
    """``omr/ResidualTracking-v0``: the adaptive controller (``controller``, default
    ``"rbf"``, any of omr-sim's built-in names) runs every step on the sensors' measurement,
    as in ``omr.simulate``, and the agent's wrench ``a * action_scale`` is added to its own
    (default ``action_scale``: a tenth of ``wrench_limit``). ``info`` carries the controller's
    wrench ``controller_tau`` and its terms (``network``, ``feedback``, ``robust``, ``pd``,
    ``w_norm``, ``awake``, ``rejected``), and ``excluded_wheels``: the indices of the wheels
    its wheel monitor has found failed and taken out (``()`` while none). The controller is
    told of the agent's wrench (omr-sim's ``Controller::sent_with``), so its monitor
    does not mistake the residual for a wheel fault. With a zero action a run is
    ``omr.simulate``'s, bit for bit. The other arguments are :class:`TrackingEnv`'s.
    """

    def __init__(
        self, scenario: Union[str, Dict[str, Any], Scenario] = "paper-fig4", *, controller: str = "rbf", **kwargs: Any
    ) -> None:
        if not isinstance(controller, str):
            raise TypeError(f"controller: expected a controller name (str), got {type(controller).__name__}")
        self._controller = controller
        super().__init__(scenario, **kwargs)
