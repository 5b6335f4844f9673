"""A Controller and a Simulator stepped from Python: the loop a researcher writes to try
their own reference, sensor model or timing. Here a circle of radius 0.5 m in 20 s at a
1 kHz control rate, with 0.5 mm of pose noise added in Python.

    python examples/custom_loop.py [--duration 20] [--neurons 25]"""

import argparse

import numpy as np

import omr


def circle(t, r=0.5, period=20.0):
    """Reference pose, velocity and acceleration (world frame), heading fixed at 0."""
    w = 2 * np.pi / period
    q = np.array([r * np.cos(w * t) - r, r * np.sin(w * t), 0.0])
    dq = np.array([-r * w * np.sin(w * t), r * w * np.cos(w * t), 0.0])
    ddq = np.array([-r * w * w * np.cos(w * t), -r * w * w * np.sin(w * t), 0.0])
    return q, dq, ddq


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--neurons", type=int, default=25)
    a = p.parse_args(argv)

    dt = 0.001
    sim = omr.Simulator(omr.Robot.preset("walker"), dt=dt, friction=True, seed=0)
    sim.reset(q=(0.02, -0.02, 0.0))
    ctrl = omr.Controller(neurons=a.neurons)
    rng = np.random.default_rng(0)
    n = int(round(a.duration / dt))
    err = np.empty(n)
    for k in range(n):
        q_d, dq_d, ddq_d = circle(k * dt)
        q_meas = sim.q + rng.normal(0.0, 0.0005, 3)
        tau = ctrl.step(q_meas, sim.v, q_d, dq_d, ddq_d, dt)
        sim.step(tau)
        err[k] = np.hypot(*(circle(sim.t)[0][:2] - sim.q[:2]))
    half = n // 2
    print(f"custom loop: {a.duration} s, {ctrl.neurons} neurons, {ctrl.awake} awake at the end")
    print(f"  position error: first half RMS {1000 * np.sqrt(np.mean(err[:half] ** 2)):.2f} mm, "
          f"second half RMS {1000 * np.sqrt(np.mean(err[half:] ** 2)):.2f} mm")
    print(f"  ||W||_F = {np.linalg.norm(ctrl.weights):.3f}, diagnostics flags: {ctrl.diagnostics['flags']}")
    return err


if __name__ == "__main__":
    main()
