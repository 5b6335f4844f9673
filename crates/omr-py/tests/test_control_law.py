"""Controller.step against control-law.md written again in NumPy (law_numpy.py): tau,
the diagnostics and the weights agree to 1e-9 relative over 1000 random steps."""

import numpy as np
import pytest

import omr
from law_numpy import NumpyLaw

GAINS = dict(kd=(200.0, 200.0, 100.0), lam=(0.5, 0.5, 0.5), gamma=(200.0, 200.0, 100.0),
             zeta=0.01, eps_n=0.5, d_b=5.0, boundary_layer=0.05)


def random_inputs(rng):
    q = rng.uniform(-1, 1, 3) * (1, 1, np.pi)
    v = rng.uniform(-1, 1, 3)
    q_d = q + rng.normal(0, 0.2, 3)
    dq_d = rng.uniform(-1, 1, 3)
    ddq_d = rng.uniform(-1, 1, 3)
    dt = rng.uniform(1e-4, 5e-3)
    return q, v, q_d, dq_d, ddq_d, dt


def rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-300)


@pytest.mark.parametrize("neurons,w_max,scale", [
    (25, float("inf"), None),
    (100, 3.0, None),           # the bound of step 13 acts
    (50, float("inf"), np.linspace(0.5, 1.5, 12)),
])
def test_thousand_random_steps_match_numpy(neurons, w_max, scale):
    rng = np.random.default_rng(neurons)
    ctrl = omr.Controller(neurons=neurons, w_max=w_max, input_scale=scale, pd=None, dormancy=None, **GAINS)
    # The network is set from the test, not taken from the controller.
    centers = rng.uniform(-1.5, 1.5, (neurons, 12))
    widths = rng.uniform(0.5, 2.0, neurons)
    ctrl.centers = centers
    ctrl.widths = widths
    ref = NumpyLaw(centers, widths, np.zeros((neurons, 3)), w_max=w_max, input_scale=scale, **GAINS)
    bound_hit = 0
    for _ in range(1000):
        args = random_inputs(rng)
        tau = ctrl.step(*args)
        tau_ref, d_ref = ref.step(*args)
        assert tau.shape == (3,) and tau.dtype == np.float64
        assert rel(tau, tau_ref) <= 1e-9
        assert rel(ctrl.weights, ref.W) <= 1e-9
        d = ctrl.diagnostics
        for k in ("e", "s", "f_hat", "robust", "s_b"):
            assert np.linalg.norm(d[k] - d_ref[k]) <= 1e-9 * max(np.linalg.norm(d_ref[k]), 1.0), k
        assert rel(d["phi"], d_ref["phi"]) <= 1e-9
        bound_hit += "WEIGHT_BOUND" in d["flags"]
    assert np.linalg.norm(ref.W) > 0.1  # the weights really adapted
    if np.isfinite(w_max):
        assert bound_hit > 0
        assert np.linalg.norm(ctrl.weights) <= w_max * (1 + 1e-12)


def test_float32_controller_follows_the_law_to_single_precision():
    rng = np.random.default_rng(7)
    ctrl = omr.Controller(neurons=25, pd=None, dormancy=None, dtype="float32", **GAINS)
    assert ctrl.dtype == "float32"
    centers = rng.uniform(-1, 1, (25, 12)).astype(np.float32).astype(np.float64)
    ctrl.centers = centers
    ref = NumpyLaw(centers, np.ones(25), np.zeros((25, 3)), w_max=np.inf, **GAINS)
    for _ in range(200):
        args = random_inputs(rng)
        tau = ctrl.step(*args)
        tau_ref, _ = ref.step(*args)
        assert rel(tau, tau_ref) <= 1e-4
    assert rel(ctrl.weights, ref.W) <= 1e-3


def test_pd_assist_adds_the_faded_pd_term():
    """With the PD assist on, tau differs from the plain law by beta(t) J^T (kp e + kv de)."""
    pd = omr.PdAssist(kp=(400, 400, 200), kv=(100, 100, 50), fade=0.5)
    ctrl = omr.Controller(neurons=25, pd=pd, dormancy=None, **GAINS)
    rng = np.random.default_rng(3)
    ref = NumpyLaw(ctrl.centers, ctrl.widths, np.zeros((25, 3)), w_max=np.inf, **GAINS)
    elapsed = 0.0
    for _ in range(300):
        q, v, q_d, dq_d, ddq_d, dt = random_inputs(rng)
        tau = ctrl.step(q, v, q_d, dq_d, ddq_d, dt)
        tau_ref, d = ref.step(q, v, q_d, dq_d, ddq_d, dt)
        beta = (1 + np.cos(np.pi * elapsed / 0.5)) / 2 if elapsed < 0.5 else 0.0
        c, s = np.cos(q[2]), np.sin(q[2])
        J = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        de = dq_d - J @ v
        pd_term = beta * J.T @ (np.array([400, 400, 200]) * d["e"] + np.array([100, 100, 50]) * de)
        assert np.linalg.norm(tau - (tau_ref + pd_term)) <= 1e-9 * max(np.linalg.norm(tau_ref), 1.0)
        elapsed += dt
