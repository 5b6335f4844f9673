"""omr.envs: the Gymnasium environments omr/Tracking-v0 and omr/ResidualTracking-v0 (one
plant, gymnasium.Env) and their Rust vector environment (gymnasium.make_vec with
vectorization_mode="vector_entry_point").

Every expectation is computed here independently of the environment: the reward from its
formula and the observation, the body-frame error from the true pose in `info`, the
residual environment with a zero action against `omr.simulate`'s run of the same scenario
and seed, the vector environment against single environments."""

import importlib.metadata

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import omr
import omr.envs

IDS = ["omr/Tracking-v0", "omr/ResidualTracking-v0"]


def make(env_id, **kw):
    kw.setdefault("scenario", "paper-fig4")
    return gym.make(env_id, **kw)


def run_episode(env, actions, seed):
    """Observations, rewards, flags and infos of the steps with `actions` after reset(seed)."""
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for a in actions:
        out.append(env.step(a))
        if out[-1][2] or out[-1][3]:
            break
    return out


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


# ---- registration ----------------------------------------------------------------------


@pytest.mark.parametrize("env_id", IDS)
def test_registered_on_import_and_made_by_name(env_id):
    assert env_id in gym.registry
    env = gym.make(env_id, scenario="paper-fig4")
    assert env.spec.id == env_id
    assert env.unwrapped.core.scenario.name == "paper-fig4"
    # The module named in the id works as well (what Gymnasium 1.x offers instead of plugins).
    env2 = gym.make("omr.envs:" + env_id, scenario="circle")
    assert env2.unwrapped.core.scenario.name == "circle"
    expected = omr.envs.ResidualTrackingEnv if "Residual" in env_id else omr.envs.TrackingEnv
    assert type(env.unwrapped) is expected


def test_the_gymnasium_entry_point_is_declared_and_registers():
    eps = [ep for ep in importlib.metadata.entry_points(group="gymnasium.envs") if ep.name == "omr"]
    assert [ep.value for ep in eps] == ["omr.envs:register_envs"]
    fn = eps[0].load()
    fn()  # a second registration changes nothing (and warns nothing: warnings are errors here)
    assert all(i in gym.registry for i in IDS)


# ---- Gymnasium's checker ---------------------------------------------------------------


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_passes_without_warnings(env_id, render_mode):
    # pytest turns every warning into an error (pyproject's filterwarnings): Gymnasium's
    # logger.warn is warnings.warn, so any complaint of the checker fails this test.
    env = make(env_id, render_mode=render_mode, duration=0.05)
    check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_spaces_are_finite_boxes_with_the_documented_layout(env_id):
    env = make(env_id, wheel_speeds=True, max_position_error=0.7).unwrapped
    obs_space, act_space = env.observation_space, env.action_space
    assert isinstance(obs_space, gym.spaces.Box) and obs_space.dtype == np.float32
    assert obs_space.shape == (12 + 4,)  # the walker has four mecanum wheels
    assert np.all(np.isfinite(obs_space.low)) and np.all(np.isfinite(obs_space.high))
    np.testing.assert_array_equal(obs_space.high[:3], np.float32([0.7, 0.7, np.pi]))
    np.testing.assert_array_equal(obs_space.high[3:6], np.float32([10, 10, 20]))
    np.testing.assert_array_equal(obs_space.low, -obs_space.high)
    assert act_space.shape == (3,) and np.all(act_space.low == -1) and np.all(act_space.high == 1)


# ---- reproducibility -------------------------------------------------------------------


@pytest.mark.parametrize("env_id", IDS)
def test_reset_with_a_seed_repeats_bit_for_bit(env_id):
    actions = np.random.default_rng(0).uniform(-1.2, 1.2, size=(150, 3))
    a, b = make(env_id, duration=1.0), make(env_id, duration=1.0)
    first = run_episode(a, actions, seed=11)
    again_other_env = run_episode(b, actions, seed=11)
    again_same_env = run_episode(a, actions, seed=11)
    for other in (again_other_env, again_same_env):
        assert len(other) == len(first) == 151
        for (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) in zip(first, other):
            assert same_bits(o1, o2) and same_bits(r1, r2) and (te1, tr1) == (te2, tr2)
            assert i1.keys() == i2.keys()
            for k in i1:
                assert same_bits(i1[k], i2[k]), k
    # Another seed draws other disturbances (paper-fig4's random wrench): another run.
    other_seed = run_episode(a, actions, seed=12)
    assert not np.array_equal(first[-1][4]["q"], other_seed[-1][4]["q"])
    # reset() after a seeded reset draws its seed from np_random: repeatable too.
    a.reset(seed=5)
    b.reset(seed=5)
    oa, ia = a.reset()
    ob, ib = b.reset()
    assert same_bits(oa, ob) and ia["seed"] == ib["seed"] != 5


def test_the_seed_is_the_runs_disturbance_seed():
    env = make("omr/Tracking-v0")
    _, info = env.reset(seed=42)
    assert info["seed"] == 42
    _, info = env.reset(seed=2**64 + 3)  # beyond 64 bits: modulo 2**64
    assert info["seed"] == 3


# ---- observation and reward ------------------------------------------------------------


def body_error(q, q_d):
    """R(phi)^T (q_d - q) and the wrapped heading error, from world poses."""
    e = np.asarray(q_d, dtype=np.float64) - np.asarray(q, dtype=np.float64)
    c, s = np.cos(q[2]), np.sin(q[2])
    eh = (e[2] + np.pi) % (2 * np.pi) - np.pi
    return np.array([c * e[0] + s * e[1], -s * e[0] + c * e[1], eh])


@pytest.mark.parametrize("env_id", IDS)
def test_reward_is_its_formula_of_the_observation_and_the_action(env_id):
    w_pos, w_head, w_eff = 3.0, 2.0, 0.5
    env = make(env_id, position_weight=w_pos, heading_weight=w_head, effort_weight=w_eff, duration=0.5)
    env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(100):
        action = rng.uniform(-1.5, 1.5, size=3)  # beyond the Box: clipped for the reward too
        obs, reward, terminated, truncated, info = env.step(action)
        a = np.clip(action, -1.0, 1.0)
        # paper-fig4's sensors are perfect: the observation's error is the true one
        # (rounded to float32), and that is what the reward weighs.
        from_obs = -(w_pos * (float(obs[0]) ** 2 + float(obs[1]) ** 2) + w_head * float(obs[2]) ** 2 + w_eff * a @ a)
        assert reward == pytest.approx(from_obs, rel=1e-5, abs=1e-9)
        e = body_error(info["q"], info["q_d"])
        np.testing.assert_allclose(info["error"], e, rtol=0, atol=1e-12)
        exact = -(w_pos * (e[0] ** 2 + e[1] ** 2) + w_head * e[2] ** 2 + w_eff * a @ a)
        assert reward == pytest.approx(exact, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(info["costs"], [w_pos * (e[0] ** 2 + e[1] ** 2), w_head * e[2] ** 2, w_eff * a @ a],
                                   rtol=1e-12, atol=1e-15)
        # The observation's error is the error of the pose, in the body frame.
        np.testing.assert_allclose(obs[:3], e.astype(np.float32), rtol=1e-6, atol=1e-7)
        assert not (terminated or truncated)


def test_observation_reference_terms_are_the_scenarios_reference_in_the_body_frame():
    env = make("omr/Tracking-v0", duration=1.0)
    sc = omr.Scenario("paper-fig4")
    env.reset(seed=0)
    for _ in range(300):
        obs, _, _, _, info = env.step(np.array([0.3, -0.2, 0.1]))
    q_d, dq_d, ddq_d = sc.reference(info["t"])
    np.testing.assert_array_equal(info["q_d"], q_d)
    c, s = np.cos(info["q"][2]), np.sin(info["q"][2])
    rot = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])  # world -> body
    np.testing.assert_allclose(obs[3:6], info["v"], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(obs[6:9], rot @ dq_d, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(obs[9:12], rot @ ddq_d, rtol=1e-6, atol=1e-7)


def test_wheel_speeds_follow_the_body_velocity_when_nothing_slips():
    # Ideal wheels (friction off) roll without slip: w_i = b_i . v / r (mecanum, 4 wheels).
    sc = omr.Scenario("paper-fig4").to_toml().replace("friction = true", "friction = false")
    env = make("omr/Tracking-v0", scenario=sc, wheel_speeds=True, duration=0.5)
    env.reset(seed=0)
    for _ in range(200):
        obs, *_ = env.step(np.array([0.4, 0.2, -0.1]))
    robot = omr.Scenario(sc).robot.to_dict()
    lx, ly, r = robot["wheels"]["lx"], robot["wheels"]["ly"], robot["wheel"]["radius"]
    vx, vy, w = (float(x) for x in obs[3:6])
    # omr-core's mecanum layout, front-left, front-right, rear-left, rear-right.
    expected = np.array([vx - vy - (lx + ly) * w, vx + vy + (lx + ly) * w,
                         vx + vy - (lx + ly) * w, vx - vy + (lx + ly) * w]) / r
    assert np.all(np.isfinite(obs[12:]))
    assert np.abs(obs[12:]).max() > 1.0
    np.testing.assert_allclose(np.sort(np.abs(obs[12:])), np.sort(np.abs(expected)), rtol=2e-2)


# ---- ends of an episode ----------------------------------------------------------------


def test_divergence_terminates_at_the_position_bound():
    env = make("omr/Tracking-v0", max_position_error=0.2)
    env.reset(seed=0)
    errors = []
    for n in range(1, 5000):
        obs, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0, 0.0]))
        errors.append(info["position_error"])
        if terminated:
            break
    assert terminated and not truncated
    assert errors[-1] > 0.2 and max(errors[:-1]) <= 0.2
    assert "max_position_error" in info["diverged"]
    assert obs in env.observation_space  # clipped at the bound
    assert np.isclose(np.hypot(info["error"][0], info["error"][1]), errors[-1])


def test_a_refused_plant_step_terminates():
    # A wrench beyond omr-sim's input limit (1e9) is refused by the plant.
    env = make("omr/Tracking-v0", action_scale=(1e12, 0.0, 0.0))
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(np.array([1.0, 0.0, 0.0]))
    assert terminated and not truncated
    assert info["diverged"].startswith("plant refused the step")


@pytest.mark.parametrize("env_id", IDS)
def test_truncated_at_the_scenarios_duration(env_id):
    env = make(env_id, duration=0.05)  # paper-fig4: 1 ms physics and control
    assert env.unwrapped.max_steps == 50
    env.reset(seed=0)
    flags = [env.step(np.zeros(3))[2:4] for _ in range(50)]
    assert flags[:-1] == [(False, False)] * 49 and flags[-1] == (False, True)
    # A duration that is no whole number of control periods ends with a shorter period.
    text = "control_rate = 100.0\n" + omr.Scenario("paper-fig4").to_toml()
    env = make(env_id, scenario=text, duration=0.055)
    assert env.unwrapped.control_dt == pytest.approx(0.01) and env.unwrapped.max_steps == 6
    env.reset(seed=0)
    ts = []
    for _ in range(6):
        _, _, terminated, truncated, info = env.step(np.zeros(3))
        ts.append(info["t"])
    assert truncated and not terminated
    np.testing.assert_allclose(ts, [0.01, 0.02, 0.03, 0.04, 0.05, 0.055])


def test_the_scenario_file_sets_the_duration():
    env = make("omr/Tracking-v0", scenario="circle")
    sc = omr.Scenario("circle")
    assert env.unwrapped.max_steps == round(sc.duration / sc.control_dt)


# ---- the residual environment against the runner ----------------------------------------


@pytest.mark.parametrize("control_rate", [None, 250.0])
def test_residual_env_with_zero_action_is_simulate_bit_for_bit(control_rate):
    text = omr.Scenario("paper-fig4").to_toml()
    if control_rate is not None:
        text = f"control_rate = {control_rate}\n" + text
    sc = omr.Scenario(text)
    env = make("omr/ResidualTracking-v0", scenario=sc, duration=0.4)
    steps = env.unwrapped.max_steps
    assert steps == round(0.4 / sc.control_dt)
    env.reset(seed=9)
    q, tau = [], []
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(np.zeros(3))
        q.append(info["q"])
        tau.append(info["tau"])
        np.testing.assert_array_equal(info["tau"], info["controller_tau"])
    assert truncated and not terminated
    run = omr.simulate(sc, controller="rbf", seed=9, duration=0.4, sample_rate=1.0 / sc.control_dt)
    assert run.q.shape == (steps + 1, 3)
    # Sample i + 1 of the run is the state after environment step i, and the wrench held
    # during it: the same bits.
    assert same_bits(np.array(q), run.q[1:])
    assert same_bits(np.array(tau), run.tau[1:])


def test_residual_action_adds_to_the_controllers_wrench():
    env = make("omr/ResidualTracking-v0", duration=0.2)
    scale = env.unwrapped.core.action_scale
    np.testing.assert_allclose(scale, 0.1 * env.unwrapped.wrench_limit)
    env.reset(seed=0)
    rng = np.random.default_rng(4)
    for _ in range(50):
        a = rng.uniform(-1.3, 1.3, size=3)
        _, _, _, _, info = env.step(a)
        assert same_bits(info["tau"], info["controller_tau"] + np.clip(a, -1, 1) * scale)
        for k in ("network", "feedback", "robust", "pd"):
            assert info[k].shape == (3,)
        assert info["awake"] > 0 and info["w_norm"] > 0 and info["rejected"] is False


def test_residual_actions_are_no_wheel_fault_to_the_monitor():
    # An exploring agent's residual (a fresh uniform draw every period, up to a tenth of the
    # wheels' limit) makes the wheel monitor find no failed wheel.
    env = make("omr/ResidualTracking-v0", scenario="circle", duration=3.0)
    env.reset(seed=3)
    rng = np.random.default_rng(11)
    excluded = set()
    for _ in range(env.unwrapped.max_steps):
        _, _, terminated, _, info = env.step(rng.uniform(-1, 1, size=3))
        assert not terminated, info["diverged"]
        excluded.update(info["excluded_wheels"])
    assert excluded == set()


@pytest.mark.parametrize("seed", [1, 2])
def test_residual_env_reports_a_wheel_the_monitor_took_out(seed):
    # A motor that dies at 1 s and is never reported: the monitor finds it within 100 ms
    # (its target) and the info names it, with and without an exploring agent's residual at
    # full scale. The controller is told of the residual: told nothing, its monitor missed
    # the dead wheel on seed 1 and found it 225 ms late on seed 2.
    event = '{ at = 1.0, action = { type = "wheel-fault", wheel = 1, fault = "zero-torque" } }'
    text = omr.Scenario("circle").to_toml().replace("\nevents = []\n", f"\nevents = [{event}]\n", 1)
    assert event in text
    for scale in (0.0, 1.0):
        env = make("omr/ResidualTracking-v0", scenario=omr.Scenario(text), duration=1.5)
        env.reset(seed=seed)
        rng = np.random.default_rng(5 + seed)
        found = None
        for _ in range(env.unwrapped.max_steps):
            _, _, _, _, info = env.step(scale * rng.uniform(-1, 1, size=3))
            if found is None and info["excluded_wheels"]:
                found = (info["t"], info["excluded_wheels"])
        assert found is not None, f"residual scale {scale}: the dead wheel was not found"
        t, wheels = found
        assert wheels == (1,) and 1.0 < t <= 1.1, f"residual scale {scale}: {found}"


def test_tracking_env_wrench_is_action_times_the_wheels_limit_and_allocation_clips_it():
    env = make("omr/Tracking-v0", duration=0.2)
    limit = env.unwrapped.wrench_limit
    # The walker: 4 mecanum wheels, 7 N m at r = 0.0762 m each: 4 x 7 / 0.0762 N along x.
    robot = omr.Scenario("paper-fig4").robot.to_dict()
    assert limit[0] == pytest.approx(4 * robot["motor"]["torque_max"] / robot["wheel"]["radius"], rel=1e-12)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5, 0.0, 0.0]))
    assert info["allocation_scale"] == 1.0 and same_bits(info["tau"], np.array([0.5, 0, 0]) * limit)
    _, _, _, _, info = env.step(np.array([1.0, 1.0, 1.0]))  # beyond the wheels: scaled down
    assert 0 < info["allocation_scale"] < 1
    np.testing.assert_allclose(info["tau_applied"], info["allocation_scale"] * info["tau"], rtol=1e-15)


# ---- rendering --------------------------------------------------------------------------


def test_render_rgb_array_draws_the_path():
    env = make("omr/Tracking-v0", render_mode="rgb_array", render_size=(400, 300), duration=2.0)
    env.reset(seed=0)
    frame0 = env.render()
    assert frame0.shape == (300, 400, 3) and frame0.dtype == np.uint8
    for _ in range(1500):
        env.step(np.array([0.2, 0.1, 0.0]))
    frame = env.render()
    assert frame.shape == (300, 400, 3) and frame.dtype == np.uint8
    # omr-lab's path plot: desired in red (200, 30, 30), actual in blue (20, 80, 200).
    red = np.all(frame == [200, 30, 30], axis=-1).sum()
    blue = np.all(frame == [20, 80, 200], axis=-1).sum()
    assert red > 50 and blue > 50
    assert not np.array_equal(frame, frame0)
    assert make("omr/Tracking-v0").unwrapped.render() is None  # no render mode: nothing


# ---- bad arguments ----------------------------------------------------------------------

BAD = [
    (dict(scenario="no-such-scenario"), ValueError, "scenario"),
    (dict(scenario=3), TypeError, "scenario"),
    (dict(position_weight=-1.0), ValueError, "position_weight"),
    (dict(heading_weight=float("nan")), ValueError, "heading_weight"),
    (dict(effort_weight="0.1"), TypeError, "effort_weight"),
    (dict(max_position_error=0.0), ValueError, "max_position_error"),
    (dict(max_position_error=float("inf")), ValueError, "max_position_error"),
    (dict(action_scale=(1.0, 2.0)), ValueError, "action_scale"),
    (dict(action_scale=(-1.0, 0.0, 0.0)), ValueError, "action_scale"),
    (dict(duration=-1.0), ValueError, "duration"),
    (dict(duration="long"), TypeError, "duration"),
    (dict(control_rate=1e6), ValueError, "control_rate"),
    (dict(control_rate=0.0), ValueError, "control_rate"),
    (dict(wheel_speeds=1), TypeError, "wheel_speeds"),
    (dict(render_mode="ansi"), ValueError, "render_mode"),
    (dict(render_size=(10, 10)), ValueError, "render_size"),
    (dict(render_size="big"), TypeError, "render_size"),
]


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("kwargs, exc, name", BAD, ids=[f"{b[2]}-{i}" for i, b in enumerate(BAD)])
def test_bad_constructor_arguments_raise_naming_them(env_id, kwargs, exc, name):
    kwargs = {"scenario": "paper-fig4", **kwargs}
    # gymnasium.make warns of an unknown render mode before the class sees it.
    cls = omr.envs.ResidualTrackingEnv if "Residual" in env_id else omr.envs.TrackingEnv
    ctor = cls if name == "render_mode" else (lambda **kw: gym.make(env_id, **kw))
    with pytest.raises(exc) as e:
        ctor(**kwargs)
    assert str(e.value).startswith(f"{name}: "), str(e.value)


def test_a_scenario_with_timing_perturbations_is_refused():
    text = omr.Scenario("paper-fig4").to_toml()
    assert "[timing]\njitter = 0.0\n" in text
    text = text.replace("[timing]\njitter = 0.0\n", "[timing]\njitter = 0.2\n")
    omr.simulate(text, duration=0.01)  # a valid scenario
    with pytest.raises(ValueError) as e:
        make("omr/Tracking-v0", scenario=text)
    assert str(e.value).startswith("scenario: ") and "timing" in str(e.value)


@pytest.mark.parametrize("controller, exc", [("nope", ValueError), (3, TypeError)])
def test_bad_controller_of_the_residual_env(controller, exc):
    with pytest.raises(exc) as e:
        make("omr/ResidualTracking-v0", controller=controller)
    assert str(e.value).startswith("controller: ")


def test_other_controllers_under_the_residual():
    env = make("omr/ResidualTracking-v0", controller="pd", duration=0.1)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(3))
    assert info["w_norm"] == 0.0 and np.any(info["feedback"] != 0)


@pytest.mark.parametrize("action, exc, msg", [(np.zeros(2), ValueError, "action: expected shape (3,)"),
                                              (np.array([0.0, np.nan, 0.0]), ValueError, "action: must be finite"),
                                              ("abc", TypeError, "action: expected real numbers"),
                                              ([1, "x", 2], TypeError, "action: expected real numbers")])
def test_bad_actions_raise_naming_the_action(action, exc, msg):
    env = make("omr/Tracking-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(exc) as e:
        env.step(action)
    assert str(e.value).startswith(msg)


# ---- the vector environment (Rust, N plants per call) ----------------------------------


@pytest.mark.parametrize("env_id", IDS)
def test_make_vec_gives_the_rust_vector_env_equal_to_single_envs(env_id):
    n = 4
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", scenario="paper-fig4",
                       duration=0.3)
    expected_type = omr.envs.ResidualTrackingVectorEnv if "Residual" in env_id else omr.envs.TrackingVectorEnv
    assert type(vec.unwrapped) is expected_type and vec.num_envs == n
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    singles = [make(env_id, duration=0.3) for _ in range(n)]
    obs, infos = vec.reset(seed=100)
    assert obs.shape == (n, 12) and obs.dtype == np.float32 and obs in vec.observation_space
    for i, s in enumerate(singles):
        o, _ = s.reset(seed=100 + i)
        assert same_bits(obs[i], o)
    rng = np.random.default_rng(2)
    for _ in range(100):
        actions = rng.uniform(-1, 1, size=(n, 3)).astype(np.float32)
        obs, rew, term, trunc, _ = vec.step(actions)
        assert rew.dtype == np.float64 and term.dtype == bool and trunc.dtype == bool
        for i, s in enumerate(singles):
            o, r, te, tr, _ = s.step(actions[i])
            assert same_bits(obs[i], o) and rew[i] == r and (term[i], trunc[i]) == (te, tr)


def test_vector_env_autoresets_on_the_next_step():
    n = 3
    vec = gym.make_vec("omr/Tracking-v0", num_envs=n, vectorization_mode="vector_entry_point",
                       scenario="paper-fig4", duration=0.01).unwrapped
    first, _ = vec.reset(seed=[7, 8, 9])
    for k in range(10):
        obs, rew, term, trunc, _ = vec.step(np.zeros((n, 3)))
        assert list(trunc) == [k == 9] * n and not term.any()
    # The step after the end: a new episode (its first observation, reward 0, no flags),
    # the action ignored.
    obs, rew, term, trunc, _ = vec.step(np.ones((n, 3)))
    assert same_bits(obs, first)  # paper-fig4 starts every episode at the same state
    assert np.all(rew == 0) and not term.any() and not trunc.any()
    seeds = [vec.core.info(i)["seed"] for i in range(n)]
    assert len(set(seeds)) == n and not set(seeds) & {7, 8, 9}
    obs2, rew2, *_ = vec.step(np.zeros((n, 3)))
    assert np.all(rew2 < 0) and not np.array_equal(obs2, obs)


def test_vector_env_copy_false_returns_the_preallocated_buffers():
    vec = gym.make_vec("omr/Tracking-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       scenario="paper-fig4", copy=False).unwrapped
    obs0, _ = vec.reset(seed=0)
    obs1, *_ = vec.step(np.zeros((2, 3)))
    assert obs0 is obs1  # one array, written in place
    copying = gym.make_vec("omr/Tracking-v0", num_envs=2, vectorization_mode="vector_entry_point",
                           scenario="paper-fig4").unwrapped
    a, _ = copying.reset(seed=0)
    b, *_ = copying.step(np.zeros((2, 3)))
    assert a is not b and not np.shares_memory(a, b)


def test_vector_env_refuses_a_wrong_batch():
    vec = gym.make_vec("omr/Tracking-v0", num_envs=2, vectorization_mode="vector_entry_point").unwrapped
    vec.reset(seed=0)
    with pytest.raises(ValueError) as e:
        vec.step(np.zeros((3, 3)))
    assert str(e.value).startswith("actions: ")
    with pytest.raises(ValueError) as e:
        vec.step(np.full((2, 3), np.nan))
    assert str(e.value).startswith("actions: must be finite")
    with pytest.raises(ValueError) as e:
        vec.core.step(np.full((2, 3), np.inf), vec._obs, vec._rewards, vec._terminations, vec._truncations)
    assert str(e.value).startswith("actions: ")
    with pytest.raises(ValueError) as e:
        vec.core.step(np.zeros((2, 3)), np.zeros((2, 5), np.float32), vec._rewards, vec._terminations,
                      vec._truncations)
    assert str(e.value).startswith("obs: ")
    with pytest.raises(TypeError) as e:
        vec.core.step(np.zeros((2, 3)), vec._obs.astype(np.float64), vec._rewards, vec._terminations,
                      vec._truncations)
    assert str(e.value).startswith("obs: ")
    with pytest.raises(ValueError) as e:
        omr.EnvCore("paper-fig4", num_envs=0)
    assert str(e.value).startswith("num_envs: ")


def test_the_vector_step_releases_the_gil():
    """Another Python thread runs while EnvCore.step steps the plants (the method of
    tests/test_gil.py: the main thread's stamps inside the call span most of it)."""
    import threading
    import time

    # 500 physics steps per environment step (control at 2 Hz), 32 plants: a long call.
    core = omr.EnvCore("paper-fig4", num_envs=32, control_rate=2.0)
    n, d = core.num_envs, core.obs_dim
    obs, rew = np.zeros((n, d), np.float32), np.zeros(n)
    term, trunc = np.zeros(n, bool), np.zeros(n, bool)
    core.reset(list(range(n)), obs)
    span = {}
    started, done = threading.Event(), threading.Event()

    def work():
        started.set()
        t0 = time.perf_counter()
        core.step(np.zeros((n, 3)), obs, rew, term, trunc)
        span["t"] = (t0, time.perf_counter())
        done.set()

    t = threading.Thread(target=work)
    t.start()
    started.wait()
    stamps = []
    while not done.is_set():
        stamps.append(time.perf_counter())
    t.join()
    t0, t1 = span["t"]
    inside = [s for s in stamps if t0 < s < t1]
    length = t1 - t0
    assert length > 0.02, length  # long enough to tell
    assert len(inside) > 1 and inside[-1] - inside[0] > 0.5 * length, (length, len(inside))
    assert np.all(rew < 0)


HOSTILE = [float("nan"), float("inf"), -1e300, "1", b"1", 1j, True, [1.0], object()]


@pytest.mark.parametrize("arg", ["position_weight", "heading_weight", "effort_weight", "max_position_error",
                                 "duration", "control_rate", "num_envs", "wheel_speeds", "record_path",
                                 "controller", "action_scale"])
@pytest.mark.parametrize("value", HOSTILE, ids=[repr(v)[:12] for v in HOSTILE])
def test_env_core_refuses_hostile_values_naming_the_argument(arg, value):
    if arg in ("wheel_speeds", "record_path") and value is True:
        return  # a valid bool
    with pytest.raises((TypeError, ValueError)) as e:
        omr.EnvCore("paper-fig4", **{arg: value})
    assert str(e.value).startswith(f"{arg}: "), str(e.value)


def test_env_core_methods_name_their_arguments():
    core = omr.EnvCore("paper-fig4", num_envs=2, record_path=True)
    obs = np.zeros((2, core.obs_dim), np.float32)
    for seeds, exc, name in [("ab", TypeError, "seeds"), ([1], ValueError, "seeds"), ([1, -1], ValueError, "seeds[1]"),
                             ([1, 2.0], TypeError, "seeds[1]"), (5, TypeError, "seeds")]:
        with pytest.raises(exc) as e:
            core.reset(seeds, obs)
        assert str(e.value).startswith(f"{name}: "), str(e.value)
    with pytest.raises(ValueError) as e:
        core.reset([1, 2], obs[:, :5].copy())
    assert str(e.value).startswith("obs: ")
    core.reset([1, 2], obs)
    for bad, exc in [(2, ValueError), (-1, ValueError), ("0", TypeError), (0.0, TypeError)]:
        with pytest.raises(exc) as e:
            core.info(bad)
        assert str(e.value).startswith("index: "), str(e.value)
    for kw, name in [(dict(width=100), "width"), (dict(height=9000), "height"), (dict(width=2.5), "width"),
                     (dict(index=2), "index")]:
        with pytest.raises((TypeError, ValueError)) as e:
            core.render(**kw)
        assert str(e.value).startswith(f"{name}: "), str(e.value)
    assert core.render(1, 300, 200).shape == (200, 300, 3)
    with pytest.raises(omr.OmrError):
        omr.EnvCore("paper-fig4").render()  # no path recorded


def test_vector_env_renders_each_sub_environment():
    vec = gym.make_vec("omr/Tracking-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       render_mode="rgb_array", render_size=(320, 240)).unwrapped
    vec.reset(seed=0)
    for _ in range(30):
        vec.step(np.array([[0.5, 0.0, 0.0], [0.0, 0.5, 0.0]]))
    frames = vec.render()
    assert len(frames) == 2 and all(f.shape == (240, 320, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[1])  # two paths
    assert gym.make_vec("omr/Tracking-v0", num_envs=2, vectorization_mode="vector_entry_point").render() is None


def test_vector_env_reset_takes_a_seed_per_env():
    vec = gym.make_vec("omr/Tracking-v0", num_envs=3, vectorization_mode="vector_entry_point").unwrapped
    vec.reset(seed=[4, None, 6])
    seeds = [vec.core.info(i)["seed"] for i in range(3)]
    assert seeds[0] == 4 and seeds[2] == 6
    with pytest.raises(ValueError) as e:
        vec.reset(seed=[1, 2])
    assert str(e.value).startswith("seed: ")
