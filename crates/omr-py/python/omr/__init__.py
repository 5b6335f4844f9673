"""omr: the direct adaptive RBF-NN controller and simulator for omni-directional mobile
robots, from Rust (omr-core, omr-sim) with numpy in and out.

>>> import omr
>>> ctrl = omr.Controller(neurons=25, pd=None, dormancy=None)
>>> tau = ctrl.step((0, 0, 0), (0, 0, 0), (0.1, 0, 0), (0, 0, 0), (0, 0, 0), 0.001)
>>> run = omr.simulate("paper-fig4", controller="rbf", seed=0, duration=1.0)
>>> runs = omr.simulate_many([("paper-fig4", "rbf", s) for s in range(4)], duration=1.0)  # in parallel

Gymnasium environments (the ``[gym]`` extra): ``import omr.envs`` registers
``omr/Tracking-v0`` and ``omr/ResidualTracking-v0``.
"""

from ._omr import (
    NEURONS,
    BusyError,
    Controller,
    Dormancy,
    EnvCore,
    Network,
    OmrError,
    PdAssist,
    Robot,
    Run,
    Scenario,
    Simulator,
    __version__,
    fit,
    scenarios,
    simulate,
    simulate_many,
)

__all__ = [
    "NEURONS",
    "BusyError",
    "Controller",
    "Dormancy",
    "EnvCore",
    "Network",
    "OmrError",
    "PdAssist",
    "Robot",
    "Run",
    "Scenario",
    "Simulator",
    "__version__",
    "fit",
    "scenarios",
    "simulate",
    "simulate_many",
]
