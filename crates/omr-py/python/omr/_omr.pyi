"""Type stubs of the native module omr._omr (checked with `python -m mypy.stubtest omr._omr`).

Errors (the rules of every entry point; the README's "Errors and refusals" has the details):

- ValueError (a value out of its domain) and TypeError (a value of the wrong kind) start
  with the name of the argument or field the user wrote (`tau: ...`, `wheel.radius: ...`)
  and say what is accepted. A refused call changes nothing. A value of the wrong kind in
  a Robot or scenario dict (`Robot(mass="90")`) is a TypeError naming the field.
- Numbers: arrays must have an integer or floating dtype (numpy arrays, or lists, tuples
  and `__array__` objects numpy makes one of); bool, complex, datetime64, timedelta64,
  str, bytes and object data raise TypeError. Scalars: int, float, numpy integer or
  floating scalars, 0-d arrays, objects with `__float__` (Fraction, Decimal); never bool,
  str, bytes or complex. Counts and seeds: int or numpy integers only.
- Bounds: `kd`, `lam`, `kp`, `kv` at most 1e9 per axis; `fit`'s `kmeans_iterations` and
  `max_epochs` at most 1_000_000; `fit` never returns a non-finite network.
- Busy objects: while `simulate(controller=ctrl)` runs (in another thread), every method
  and property of `ctrl` raises BusyError; `repr` never raises. Arguments are converted
  before the object is used, so their `__float__` / `__array__` may call it.
- Ctrl-C: `fit` and `simulate` raise KeyboardInterrupt within about 10 ms of work
  when called on the main thread (an interrupted `simulate(log=path)` writes nothing).
- Pickles of Robot and Scenario (and every `to_bytes`) are CRC-checked: corrupted,
  truncated or foreign data raises ValueError naming `data`.
- Everything else is an OmrError. No input makes Rust panic (no PanicException).
"""

import os
from typing import final, Any, Dict, Iterable, List, Optional, Sequence, Tuple, Type, TypeVar, Union

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "OmrError",
    "BusyError",
    "NEURONS",
    "Controller",
    "PdAssist",
    "Dormancy",
    "Network",
    "Robot",
    "Simulator",
    "Scenario",
    "Run",
    "EnvCore",
    "fit",
    "_rebuild",
    "simulate",
    "simulate_many",
    "scenarios",
]

__version__: str
NEURONS: List[int]

_ArrayLike = npt.ArrayLike
_F64Array = npt.NDArray[np.float64]
_T = TypeVar("_T")

class OmrError(Exception):
    """Base class of omr's errors other than ValueError and TypeError."""

class BusyError(RuntimeError):
    """An omr.Controller or omr.Simulator called while another call uses it.

    simulate(controller=ctrl) holds ctrl for the whole run, without the GIL: every method
    and property of ctrl called from another thread meanwhile raises this (a
    RuntimeError, never a PanicException). The object is unchanged: wait for the other
    call to return, or work on a copy made before (copy.copy(obj)). Callbacks of a call
    (an argument's `__float__` or `__array__`) run before the object is used, so they may
    use it freely.
    """


@final
class PdAssist:
    """Parallel PD assist of the learning stage; pass as Controller(pd=...)."""

    def __new__(
        cls,
        *,
        kp: Optional[_ArrayLike] = None,
        kv: Optional[_ArrayLike] = None,
        fade: Optional[float] = None,
    ) -> "PdAssist": ...
    @property
    def kp(self) -> Tuple[float, float, float]: ...
    @property
    def kv(self) -> Tuple[float, float, float]: ...
    @property
    def fade(self) -> float: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __reduce__(self) -> Any: ...

@final
class Dormancy:
    """Dormant neurons; pass as Controller(dormancy=...)."""

    def __new__(
        cls,
        *,
        activation_threshold: Optional[float] = None,
        sleep_after: Optional[float] = None,
        wake_checks: Optional[int] = None,
        novelty_threshold: Optional[float] = None,
        s_floor: Optional[float] = None,
        width_factor: Optional[float] = None,
        min_width: Optional[float] = None,
        max_width: Optional[float] = None,
    ) -> "Dormancy": ...
    @property
    def activation_threshold(self) -> float: ...
    @property
    def sleep_after(self) -> float: ...
    @property
    def wake_checks(self) -> int: ...
    @property
    def novelty_threshold(self) -> float: ...
    @property
    def s_floor(self) -> float: ...
    @property
    def width_factor(self) -> float: ...
    @property
    def min_width(self) -> float: ...
    @property
    def max_width(self) -> float: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __reduce__(self) -> Any: ...

@final
class Network:
    """An RBF network fitted offline by omr.fit (the paper's RBF-NN-A)."""

    @property
    def centers(self) -> _F64Array: ...
    @property
    def widths(self) -> _F64Array: ...
    @property
    def weights(self) -> _F64Array: ...
    @property
    def input_scale(self) -> _F64Array: ...
    @property
    def neurons(self) -> int: ...
    @property
    def dtype(self) -> str: ...
    @property
    def least_squares_error(self) -> float: ...
    @property
    def final_error(self) -> float: ...
    @property
    def epochs(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def errors(self) -> List[float]: ...

@final
class Controller:
    """The direct adaptive RBF-NN controller (omr-core), f64 or f32."""

    def __new__(
        cls,
        *,
        neurons: int = 25,
        kd: Optional[_ArrayLike] = None,
        lam: Optional[_ArrayLike] = None,
        gamma: Optional[_ArrayLike] = None,
        zeta: float = 0.01,
        eps_n: float = 0.5,
        d_b: float = 5.0,
        boundary_layer: float = 0.05,
        w_max: float = ...,
        input_scale: Optional[_ArrayLike] = None,
        pd: Optional[PdAssist] = ...,
        dormancy: Optional[Dormancy] = ...,
        seed: int = 0,
        dtype: str = "float64",
    ) -> "Controller": ...
    @classmethod
    def from_network(cls: Type[_T], network: Network, **kwargs: Any) -> _T: ...
    # Every method and property of a Controller raises BusyError while another call uses
    # it (simulate(controller=...) in another thread, or a callback of a call on it).
    def step(
        self,
        q: _ArrayLike,
        v: _ArrayLike,
        q_d: _ArrayLike,
        dq_d: _ArrayLike,
        ddq_d: _ArrayLike,
        dt: float,
        out: Optional[_F64Array] = None,
    ) -> _F64Array: ...
    # The benchmark-only methods (_noop, _noop_sig, _step_pyo3, _noop_fast, _read_fast,
    # _read_dt_fast, _timed_step) and functions (_bench_step, _bench_step_each,
    # _bench_timer, _bench_run) exist only in a build with the `bench` cargo feature
    # (benchmarks/step_overhead.py); the shipped module has none of them.
    @property
    def diagnostics(self) -> Dict[str, Any]: ...
    @property
    def config(self) -> Dict[str, Any]: ...
    @property
    def centers(self) -> _F64Array: ...
    @centers.setter
    def centers(self, value: _ArrayLike) -> None: ...
    @property
    def widths(self) -> _F64Array: ...
    @widths.setter
    def widths(self, value: _ArrayLike) -> None: ...
    @property
    def weights(self) -> _F64Array: ...
    @weights.setter
    def weights(self, value: _ArrayLike) -> None: ...
    @property
    def neurons(self) -> int: ...
    @property
    def dtype(self) -> str: ...
    @property
    def awake(self) -> int: ...
    @property
    def elapsed(self) -> float: ...
    def reset(self) -> None: ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes) -> "Controller": ...
    def __reduce__(self) -> Any: ...
    def __copy__(self) -> "Controller": ...
    def __deepcopy__(self, memo: Any) -> "Controller": ...

def fit(
    X: _ArrayLike,
    tau: _ArrayLike,
    *,
    neurons: int = 25,
    dtype: str = "float64",
    centers: str = "random",
    seed: int = 0,
    center_range: float = 1.0,
    kmeans_iterations: int = 10,
    width: float = 1.0,
    width_factor: Optional[float] = None,
    input_scale: Optional[_ArrayLike] = None,
    ridge: float = 1e-06,
    learning_rate: float = 0.3,
    max_epochs: int = 300,
    target_error: float = 0.01,
) -> Network: ...

@final
class Robot:
    """A planar omni-directional robot (omr-sim's Robot)."""

    def __new__(
        cls,
        *,
        preset: Optional[str] = None,
        name: Optional[str] = None,
        mass: Optional[float] = None,
        inertia: Optional[float] = None,
        footprint: Optional[_ArrayLike] = None,
        wheels: Optional[Dict[str, Any]] = None,
        wheel: Optional[Dict[str, Any]] = None,
        motor: Optional[Dict[str, Any]] = None,
        ground: Optional[Dict[str, Any]] = None,
        payload: Optional[Dict[str, Any]] = None,
    ) -> "Robot": ...
    @staticmethod
    def preset(name: str) -> "Robot": ...
    @staticmethod
    def presets() -> List[str]: ...
    @staticmethod
    def from_toml(text: str) -> "Robot": ...
    def to_toml(self) -> str: ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes) -> "Robot": ...
    def to_dict(self) -> Dict[str, Any]: ...
    @property
    def name(self) -> str: ...
    @property
    def mass(self) -> float: ...
    @property
    def inertia(self) -> float: ...
    @property
    def footprint(self) -> Tuple[float, float]: ...
    @property
    def wheel_radius(self) -> float: ...
    @property
    def wheel_inertia(self) -> float: ...
    @property
    def wheel_count(self) -> int: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __reduce__(self) -> Any: ...

@final
class Simulator:
    """The rapier2d plant stepped from Python."""

    def __new__(cls, robot: Robot, dt: float = 0.001, friction: bool = True, seed: int = 0) -> "Simulator": ...
    def reset(self, q: Optional[_ArrayLike] = None, v: Optional[_ArrayLike] = None) -> None: ...
    def step(self, tau: _ArrayLike) -> None: ...
    @property
    def q(self) -> _F64Array: ...
    @property
    def v(self) -> _F64Array: ...
    @property
    def t(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def measurement(self) -> Tuple[_F64Array, _F64Array]: ...
    @property
    def kinetic_energy(self) -> float: ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes) -> "Simulator": ...
    def __reduce__(self) -> Any: ...
    def __copy__(self) -> "Simulator": ...
    def __deepcopy__(self, memo: Any) -> "Simulator": ...

@final
class Scenario:
    """A scenario: a built-in name, TOML text or a dict."""

    def __new__(cls, source: Union[str, Dict[str, Any], "Scenario"]) -> "Scenario": ...
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def duration(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def control_ratio(self) -> int: ...
    @property
    def control_dt(self) -> float: ...
    @property
    def friction(self) -> bool: ...
    @property
    def seed(self) -> int: ...
    @property
    def robot(self) -> Robot: ...
    def reference(self, t: float) -> Tuple[_F64Array, _F64Array, _F64Array]: ...
    def simulator(self, seed: Optional[int] = None) -> Simulator: ...
    def to_toml(self) -> str: ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes) -> "Scenario": ...
    def __reduce__(self) -> Any: ...

@final
class Run:
    """One finished run: numpy time series and metrics."""

    @property
    def t(self) -> _F64Array: ...
    @property
    def q(self) -> _F64Array: ...
    @property
    def q_d(self) -> _F64Array: ...
    @property
    def tau(self) -> _F64Array: ...
    @property
    def w_norm(self) -> _F64Array: ...
    @property
    def s_norm(self) -> _F64Array: ...
    @property
    def disturbance(self) -> _F64Array: ...
    @property
    def metrics(self) -> Dict[str, Any]: ...
    @property
    def scenario(self) -> str: ...
    @property
    def controller(self) -> str: ...
    @property
    def seed(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def control_dt(self) -> float: ...
    @property
    def duration(self) -> float: ...
    @staticmethod
    def _from_state(state: Dict[str, Any]) -> "Run": ...
    def __reduce__(self) -> Any: ...

@final
class EnvCore:
    """The engine of omr.envs: N plants of one scenario (and N controllers for the residual
    environment) stepped together in Rust, in parallel and without the GIL."""

    def __new__(
        cls,
        scenario: Union[str, Dict[str, Any], "Scenario"],
        *,
        num_envs: int = 1,
        controller: Optional[str] = None,
        wheel_speeds: bool = False,
        position_weight: float = 100.0,
        heading_weight: float = 10.0,
        effort_weight: float = 0.01,
        max_position_error: float = 1.0,
        action_scale: Optional[_ArrayLike] = None,
        duration: Optional[float] = None,
        control_rate: Optional[float] = None,
        record_path: bool = False,
    ) -> "EnvCore": ...
    def reset(self, seeds: Sequence[int], obs: npt.NDArray[np.float32]) -> None: ...
    def step(
        self,
        actions: _ArrayLike,
        obs: npt.NDArray[np.float32],
        reward: _F64Array,
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
    ) -> None: ...
    def info(self, index: int) -> Dict[str, Any]: ...
    def render(self, index: int = 0, width: int = 640, height: int = 480) -> npt.NDArray[np.uint8]: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def obs_low(self) -> npt.NDArray[np.float32]: ...
    @property
    def obs_high(self) -> npt.NDArray[np.float32]: ...
    @property
    def action_scale(self) -> _F64Array: ...
    @property
    def wrench_limit(self) -> _F64Array: ...
    @property
    def control_dt(self) -> float: ...
    @property
    def max_steps(self) -> int: ...
    @property
    def scenario(self) -> "Scenario": ...
    @property
    def controller(self) -> Optional[str]: ...
    @property
    def weights(self) -> Tuple[float, float, float]: ...
    @property
    def max_position_error(self) -> float: ...

def simulate(
    scenario: Union[str, Dict[str, Any], Scenario],
    controller: Optional[Union[str, Controller]] = None,
    seed: Optional[int] = None,
    log: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    duration: Optional[float] = None,
    sample_rate: float = 100.0,
) -> Run: ...
def simulate_many(
    jobs: Iterable[Union[Tuple[Any, ...], List[Any], Dict[str, Any]]],
    workers: Optional[int] = None,
    *,
    duration: Optional[float] = None,
    sample_rate: float = 100.0,
) -> List[Run]: ...
def scenarios() -> List[str]: ...
def _rebuild(cls: Type[_T], kwargs: Dict[str, Any]) -> _T: ...
