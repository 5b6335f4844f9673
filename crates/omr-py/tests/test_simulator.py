"""Simulator(friction=False) (ideal wheels) against closed forms and an independently
integrated rigid body: pure translation and rotation under a constant wrench, a
combined motion integrated in NumPy with the same semi-implicit Euler, and the energy
balance (kinetic energy = work of the wrench)."""

import numpy as np
import pytest

import omr

DT = 0.001


@pytest.fixture
def robot():
    return omr.Robot.preset("walker")


def test_constant_force_translation_is_the_semi_implicit_parabola(robot):
    sim = omr.Simulator(robot, dt=DT, friction=False)
    F, m, n = np.array([10.0, -6.0]), robot.mass, 1000
    for _ in range(n):
        sim.step((F[0], F[1], 0.0))
    a = F / m
    # v_n = a n dt, x_n = a dt^2 n (n + 1) / 2 (semi-implicit Euler); continuous: a t^2 / 2.
    np.testing.assert_allclose(sim.v[:2], a * n * DT, rtol=1e-9)
    np.testing.assert_allclose(sim.q[:2], a * DT**2 * n * (n + 1) / 2, rtol=1e-9)
    np.testing.assert_allclose(sim.q[:2], a * (n * DT) ** 2 / 2, rtol=2e-3)
    assert abs(sim.q[2]) < 1e-12 and sim.t == pytest.approx(n * DT)


def test_constant_moment_rotation(robot):
    sim = omr.Simulator(robot, dt=DT, friction=False)
    M, I, n = 2.0, robot.inertia, 1000
    for _ in range(n):
        sim.step((0.0, 0.0, M))
    assert sim.v[2] == pytest.approx(M / I * n * DT, rel=1e-9)
    assert sim.q[2] == pytest.approx(M / I * DT**2 * n * (n + 1) / 2, rel=1e-6)
    assert np.abs(sim.q[:2]).max() < 1e-12


def test_combined_motion_matches_an_independent_rigid_body(robot):
    """Body-frame force while turning: the world-frame force rotates with the body."""
    m, I = robot.mass, robot.inertia
    sim = omr.Simulator(robot, dt=DT, friction=False)
    q0, v0 = np.array([0.5, -0.2, 0.3]), np.array([0.2, 0.1, 0.4])
    sim.reset(q=q0, v=v0)
    tau = np.array([8.0, 3.0, 1.5])
    # Independent integration: world-frame linear velocity, semi-implicit Euler.
    c, s = np.cos(q0[2]), np.sin(q0[2])
    x, phi = q0[:2].copy(), q0[2]
    vw, w = np.array([c * v0[0] - s * v0[1], s * v0[0] + c * v0[1]]), v0[2]
    n = 800
    for _ in range(n):
        sim.step(tau)
        c, s = np.cos(phi), np.sin(phi)
        vw = vw + DT * np.array([c * tau[0] - s * tau[1], s * tau[0] + c * tau[1]]) / m
        w = w + DT * tau[2] / I
        x = x + DT * vw
        phi = phi + DT * w
    np.testing.assert_allclose(sim.q, [x[0], x[1], phi], rtol=1e-6, atol=1e-9)
    c, s = np.cos(phi), np.sin(phi)
    v_body = [c * vw[0] + s * vw[1], -s * vw[0] + c * vw[1], w]
    np.testing.assert_allclose(sim.v, v_body, rtol=1e-6, atol=1e-9)


def test_energy_balance_without_losses(robot):
    """No friction, no losses: the chassis' kinetic energy gained is the work of the wrench."""
    sim = omr.Simulator(robot, dt=DT, friction=False)
    rng = np.random.default_rng(1)
    work = 0.0

    def energy():
        v = sim.v
        return 0.5 * robot.mass * (v[0] ** 2 + v[1] ** 2) + 0.5 * robot.inertia * v[2] ** 2

    e0 = energy()
    for k in range(1500):
        tau = rng.uniform(-1, 1, 3) * (10, 10, 2) if k % 100 == 0 else tau
        v_before = sim.v
        sim.step(tau)
        work += tau @ (0.5 * (v_before + sim.v)) * DT
    # Exact for translation; the body-frame wrench over a turning step costs O(dt w) (1e-6 here).
    assert energy() - e0 == pytest.approx(work, rel=1e-5, abs=1e-12)


def test_friction_loses_energy(robot):
    """With the wheel-ground model the same push ends with less kinetic energy."""
    ideal, real = omr.Simulator(robot, friction=False), omr.Simulator(robot, friction=True)
    for _ in range(1000):
        ideal.step((20.0, 0.0, 0.0))
        real.step((20.0, 0.0, 0.0))
    assert real.kinetic_energy < 0.95 * ideal.kinetic_energy


def test_reset_repeats_and_seeds(robot):
    sim = omr.Simulator(robot, dt=DT, friction=True, seed=3)
    for _ in range(100):
        sim.step((5.0, 1.0, 0.5))
    q1 = sim.q
    sim.reset()
    assert sim.t == 0.0 and np.array_equal(sim.q, np.zeros(3))
    for _ in range(100):
        sim.step((5.0, 1.0, 0.5))
    assert np.array_equal(sim.q, q1)
    mq, mv = sim.measurement
    assert np.array_equal(mq, sim.q) and np.array_equal(mv, sim.v)  # ideal sensors by default


def test_custom_robot_is_used():
    light = omr.Robot(mass=45.0, inertia=3.5)
    assert light.mass == 45.0 and light.wheel_count == 4
    sim = omr.Simulator(light, friction=False)
    for _ in range(100):
        sim.step((9.0, 0.0, 0.0))
    assert sim.v[0] == pytest.approx(9.0 / 45.0 * 0.1, rel=1e-9)
    omni = omr.Robot(wheels={"kind": "omni", "angles_deg": [90, 210, 330], "distance": 0.2})
    assert omni.wheel_count == 3
