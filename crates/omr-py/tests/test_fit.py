"""Offline fitting of NN-A from NumPy arrays: the reported errors are recomputed here from
the returned network (normalized error of fit.rs's docs, evaluated in NumPy), refinement
never raises it, and a controller built from the network starts from (and resets to) it."""

import numpy as np
import pytest

import omr


def samples(n, seed):
    """Inverse dynamics of a planar rigid body with viscous losses, tau = M dv + D v."""
    rng = np.random.default_rng(seed)
    dv = rng.uniform(-0.5, 0.5, (n, 3))
    v = rng.uniform(-0.5, 0.5, (n, 3))
    M, D = np.diag([90.0, 90.0, 7.0]), np.diag([8.0, 8.0, 1.0])
    X = np.hstack([dv, v, v, np.zeros((n, 3))])
    return X, dv @ M.T + v @ D.T


def normalized_error(net, X, tau):
    x = X * net.input_scale
    d2 = ((x[:, None, :] - net.centers[None, :, :]) ** 2).sum(axis=2)
    phi = np.exp(-d2 / (2 * net.widths[None, :] ** 2))
    scale = np.sqrt(np.mean(tau**2, axis=0))
    return np.mean(np.sum(((phi @ net.weights - tau) / scale) ** 2, axis=1)) / 3


@pytest.mark.parametrize("kw", [dict(), dict(centers="kmeans", width=0.8, neurons=50),
                                dict(width_factor=2.0, centers="kmeans"), dict(dtype="float32")])
def test_reported_errors_are_the_networks(kw):
    X, tau = samples(300, 1)
    net = omr.fit(X, tau, max_epochs=15, **kw)
    assert net.centers.shape == (net.neurons, 12) and net.weights.shape == (net.neurons, 3)
    assert net.epochs <= 15 and len(net.errors) == net.epochs + 1
    assert net.errors[0] == net.least_squares_error and net.errors[-1] == net.final_error
    assert all(b <= a for a, b in zip(net.errors, net.errors[1:]))  # never increases
    tol = 1e-9 if net.dtype == "float64" else 1e-3
    assert normalized_error(net, X, tau) == pytest.approx(net.final_error, rel=tol)
    assert net.converged == (net.final_error <= 0.01)
    assert net.final_error < 0.5  # the fit explains most of the variance


def test_controller_from_network_starts_from_it_and_resets_to_it():
    X, tau = samples(300, 2)
    scale = np.r_[np.full(3, 2.0), np.ones(9)]
    net = omr.fit(X, tau, neurons=25, input_scale=scale, max_epochs=10)
    ctrl = omr.Controller.from_network(net, pd=None, dormancy=None)
    for name in ("centers", "widths", "weights"):
        assert np.array_equal(getattr(ctrl, name), getattr(net, name)), name
    q = np.zeros(3)
    for _ in range(50):
        ctrl.step(q, (0.1, 0, 0), (0.05, 0, 0), (0.2, 0, 0), (0, 0, 0), 0.001)
    assert not np.array_equal(ctrl.weights, net.weights)
    ctrl.reset()
    assert np.array_equal(ctrl.weights, net.weights)
    # The network term equals the fitted model evaluated here in NumPy at the step's
    # network input (input_scale carried over). With the reference on the measured state
    # (e = de = s = 0, heading 0 so J = I) control-law.md's steps 1-6 give
    # X = [ddq_d, dq_d, v, q] exactly, the feedback and robust terms vanish, and tau = f_hat.
    q, v, ddq_d = np.array([0.3, -0.2, 0.0]), np.array([0.1, 0.05, 0.0]), np.array([0.2, -0.1, 0.0])
    tau = ctrl.step(q, v, q, v, ddq_d, 0.001)
    x = np.r_[ddq_d, v, v, q] * scale
    phi = np.exp(-((x[None, :] - net.centers) ** 2).sum(axis=1) / (2 * net.widths**2))
    f_hat = phi @ net.weights
    d = ctrl.diagnostics
    assert np.allclose(d["phi"], phi, rtol=1e-12, atol=1e-300)
    assert phi.max() > 1e-3  # the input is where the network was fitted: phi is not all 0
    assert np.allclose(d["f_hat"], f_hat, rtol=1e-12, atol=1e-12 * np.abs(f_hat).max())
    assert np.allclose(tau, f_hat, rtol=1e-12, atol=1e-12 * np.abs(f_hat).max())
    blob = omr.Controller.from_bytes(ctrl.to_bytes())
    assert np.array_equal(blob.weights, net.weights)


def test_from_network_refuses_mismatches():
    X, tau = samples(100, 3)
    net = omr.fit(X, tau, max_epochs=2)
    with pytest.raises(ValueError, match="^neurons"):
        omr.Controller.from_network(net, neurons=50)
    with pytest.raises(ValueError, match="^dtype"):
        omr.Controller.from_network(net, dtype="float32")
    with pytest.raises(ValueError, match="^w_max"):
        omr.Controller.from_network(net, w_max=1e-3)  # the prior's weights exceed it
    with pytest.raises(ValueError, match="^kd"):
        omr.Controller.from_network(net, kd=(-1, 0, 0))
