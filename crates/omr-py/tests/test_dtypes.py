"""Only real numbers come in: every entry point x every kind of value numpy or Python would
reinterpret raises TypeError naming the argument, and nothing changes.

What broke: arrays went through numpy's float64 conversion, so datetime64 arrays came in
as days since the epoch, numeric strings as numbers, complex values without their
imaginary part (a ComplexWarning at most), object arrays element by element, bools as
0/1. The rule (src/convert/, one place): arrays must have an integer or floating dtype
(numpy arrays, or sequences numpy makes one of); scalars must be an int or float (or a
numpy integer/floating scalar, or an object with `__float__` / `__index__`) -- never a
bool, str, bytes, complex, datetime64 or timedelta64."""

import datetime
import decimal

import numpy as np
import pytest

import omr

GOOD = dict(q=(0.0, 0.0, 0.1), v=(0.1, 0.0, 0.0), q_d=(0.2, 0.1, 0.0), dq_d=(0.1, 0.0, 0.0),
            ddq_d=(0.0, 0.0, 0.0), dt=0.001)
ROBOT = omr.Robot.preset("walker")
X = np.random.default_rng(0).uniform(-1, 1, (20, 12))
TAU = np.ones((20, 3))


def bad_arrays(shape):
    """Values of `shape` whose dtype is not a real number (numpy arrays and Python lists)."""
    arrays = {
        "datetime64": np.zeros(shape, dtype="datetime64[D]"),
        "timedelta64": np.zeros(shape, dtype="timedelta64[s]"),
        "str": np.full(shape, "1.5"),
        "bytes": np.full(shape, b"1"),
        "complex": np.ones(shape, dtype=complex),
        "object": np.ones(shape).astype(object),
        "bool": np.ones(shape, dtype=bool),
    }
    out = dict(arrays)
    out["str list"] = arrays["str"].tolist()
    out["complex list"] = arrays["complex"].tolist()
    out["bool list"] = arrays["bool"].tolist()
    out["Decimal list"] = np.vectorize(decimal.Decimal, otypes=[object])(np.ones(shape)).tolist()
    out["date list"] = np.full(shape, datetime.date(2020, 1, 1), dtype=object).tolist()
    out["bytes"] = b"123"
    out["str"] = "1, 2, 3"
    return out


BAD_REALS = {
    "str": "1.5", "bytes": b"1", "bool": True, "numpy bool": np.bool_(True), "complex": 1 + 0j,
    "numpy complex": np.complex128(1), "datetime64": np.datetime64("2020-01-01"),
    "timedelta64": np.timedelta64(1, "s"), "array": np.array([0.5]), "list": [0.5],
}
BAD_INTS = dict(BAD_REALS, float=2.0, **{"numpy float": np.float64(2.0)})


def controller():
    c = omr.Controller(neurons=25)
    c.step(**GOOD)
    return c


# (entry point, argument named, kind of value, call with the bad value)
ARRAY_ENTRIES = [
    ("Controller kd", "kd", (3,), lambda b: omr.Controller(kd=b)),
    ("Controller lam", "lam", (3,), lambda b: omr.Controller(lam=b)),
    ("Controller gamma", "gamma", (3,), lambda b: omr.Controller(gamma=b)),
    ("Controller input_scale", "input_scale", (12,), lambda b: omr.Controller(input_scale=b)),
    ("PdAssist kp", "kp", (3,), lambda b: omr.PdAssist(kp=b)),
    ("PdAssist kv", "kv", (3,), lambda b: omr.PdAssist(kv=b)),
    ("fit X", "X", (20, 12), lambda b: omr.fit(b, TAU, max_epochs=1)),
    ("fit tau", "tau", (20, 3), lambda b: omr.fit(X, b, max_epochs=1)),
    ("fit input_scale", "input_scale", (12,), lambda b: omr.fit(X, TAU, input_scale=b, max_epochs=1)),
    ("Simulator.reset q", "q", (3,), lambda b: omr.Simulator(ROBOT).reset(q=b)),
    ("Simulator.reset v", "v", (3,), lambda b: omr.Simulator(ROBOT).reset(v=b)),
    ("Simulator.step", "tau", (3,), lambda b: omr.Simulator(ROBOT).step(b)),
    ("Robot footprint", "footprint", (2,), lambda b: omr.Robot(footprint=b)),
] + [
    (f"Controller.step {a}", a, (3,), (lambda a: lambda b: controller().step(**dict(GOOD, **{a: b})))(a))
    for a in ("q", "v", "q_d", "dq_d", "ddq_d")
] + [
    (f"Controller.{a} =", a, shape, (lambda a: lambda b: setattr(controller(), a, b))(a))
    for a, shape in (("centers", (25, 12)), ("widths", (25,)), ("weights", (25, 3)))
]

REAL_ENTRIES = [
    (f"Controller {a}", a, (lambda a: lambda b: omr.Controller(**{a: b}))(a))
    for a in ("zeta", "eps_n", "d_b", "boundary_layer", "w_max")
] + [
    ("Controller.step dt", "dt", lambda b: controller().step(**dict(GOOD, dt=b))),
    ("PdAssist fade", "fade", lambda b: omr.PdAssist(fade=b)),
    ("Simulator dt", "dt", lambda b: omr.Simulator(ROBOT, dt=b)),
    ("Scenario.reference t", "t", lambda b: omr.Scenario("paper-fig4").reference(b)),
    ("simulate duration", "duration", lambda b: omr.simulate("paper-fig4", duration=b)),
    ("simulate sample_rate", "sample_rate", lambda b: omr.simulate("paper-fig4", duration=0.01, sample_rate=b)),
    ("Robot mass", "mass", lambda b: omr.Robot(mass=b)),
    ("Robot inertia", "inertia", lambda b: omr.Robot(inertia=b)),
] + [
    (f"Dormancy {a}", a, (lambda a: lambda b: omr.Dormancy(**{a: b}))(a))
    for a in ("activation_threshold", "sleep_after", "novelty_threshold", "s_floor", "width_factor",
              "min_width", "max_width")
] + [
    (f"fit {a}", a, (lambda a: lambda b: omr.fit(X, TAU, max_epochs=1, **{a: b}))(a))
    for a in ("center_range", "width", "width_factor", "ridge", "learning_rate", "target_error")
]

INT_ENTRIES = [
    ("Controller neurons", "neurons", lambda b: omr.Controller(neurons=b)),
    ("Controller seed", "seed", lambda b: omr.Controller(seed=b)),
    ("Dormancy wake_checks", "wake_checks", lambda b: omr.Dormancy(wake_checks=b)),
    ("Simulator seed", "seed", lambda b: omr.Simulator(ROBOT, seed=b)),
    ("Scenario.simulator seed", "seed", lambda b: omr.Scenario("paper-fig4").simulator(seed=b)),
    ("simulate seed", "seed", lambda b: omr.simulate("paper-fig4", seed=b, duration=0.01)),
] + [
    (f"fit {a}", a, (lambda a: lambda b: omr.fit(X, TAU, **{"max_epochs": 1, a: b}))(a))
    for a in ("neurons", "seed", "kmeans_iterations", "max_epochs")
]


def refused_naming(arg, fn):
    """TypeError whose message starts with `arg` (or one of its entries, `arg[0]`)."""
    with pytest.raises(TypeError) as info:
        fn()
    assert str(info.value).startswith((f"{arg}:", f"{arg}[")), str(info.value)


@pytest.mark.parametrize("kind", list(bad_arrays((3,))))
@pytest.mark.parametrize("entry,arg,shape,fn", ARRAY_ENTRIES, ids=[e[0] for e in ARRAY_ENTRIES])
def test_arrays_of_other_kinds_are_refused(entry, arg, shape, fn, kind):
    refused_naming(arg, lambda: fn(bad_arrays(shape)[kind]))


@pytest.mark.parametrize("kind", list(BAD_REALS))
@pytest.mark.parametrize("entry,arg,fn", REAL_ENTRIES, ids=[e[0] for e in REAL_ENTRIES])
def test_scalars_of_other_kinds_are_refused(entry, arg, fn, kind):
    refused_naming(arg, lambda: fn(BAD_REALS[kind]))


@pytest.mark.parametrize("kind", list(BAD_INTS))
@pytest.mark.parametrize("entry,arg,fn", INT_ENTRIES, ids=[e[0] for e in INT_ENTRIES])
def test_counts_of_other_kinds_are_refused(entry, arg, fn, kind):
    refused_naming(arg, lambda: fn(BAD_INTS[kind]))


@pytest.mark.parametrize("kind", ["datetime64", "timedelta64", "bytes", "complex", "object"])
@pytest.mark.parametrize("where", ["Scenario", "Robot wheels", "Robot payload"])
def test_dicts_refuse_numpy_values_toml_has_no_kind_for(where, kind):
    bad = bad_arrays((2,))[kind]
    if where == "Scenario":
        src = {"name": "x", "robot": "walker", "duration": 1.0,
               "reference": {"type": "circle", "radius": 1.0, "period": 10.0, "center": bad}}
        refused_naming("reference.center", lambda: omr.Scenario(src))
    elif where == "Robot wheels":
        refused_naming("wheels.lx", lambda: omr.Robot(wheels={"kind": "mecanum", "lx": bad, "ly": 0.2}))
    else:
        refused_naming("payload.offset", lambda: omr.Robot(payload={"mass": 1.0, "offset": bad}))


@pytest.mark.parametrize("value", ["90", b"90", 90 + 0j, decimal.Decimal(90), np.datetime64("2020-01-01")])
def test_robot_fields_name_the_field_for_any_wrong_kind(value):
    with pytest.raises((TypeError, ValueError)) as info:
        omr.Robot(mass=value)
    assert str(info.value).startswith("mass:"), str(info.value)


def test_real_numbers_of_every_accepted_kind_give_the_same_result():
    """int and float dtypes, numpy scalars, Python ints, objects with __float__ (Fraction):
    the same step as with float64 (compared to a float64 call, bit for bit)."""
    import fractions
    base = controller()
    want = omr.Controller.from_bytes(base.to_bytes()).step(**GOOD)
    q_d = (0.2, 0.1, 0.0)
    for variant in [np.array([2, 1, 0]) / 10, np.array([0.2, 0.1, 0.0], dtype=">f8"), [0.2, 0.1, 0],
                    (0.2, 0.1, 0), np.array([0.2, 0.1, 0.0])[::1]]:
        got = omr.Controller.from_bytes(base.to_bytes()).step(**dict(GOOD, q_d=variant))
        assert np.array_equal(got, want), variant
    for dt in [np.float64(0.001), fractions.Fraction(1, 1000), np.array(0.001)]:
        got = omr.Controller.from_bytes(base.to_bytes()).step(**dict(GOOD, dt=dt))
        assert np.array_equal(got, want), dt
    assert omr.Controller(neurons=np.int64(25), seed=np.uint8(3)).neurons == 25
    assert q_d == GOOD["q_d"]


MASKED_ENTRIES = [
    ("q", (3,), lambda b: controller().step(**dict(GOOD, q=b))),
    ("tau", (3,), lambda b: omr.Simulator(ROBOT).step(b)),
    ("kd", (3,), lambda b: omr.Controller(kd=b)),
    ("X", (20, 12), lambda b: omr.fit(b, TAU, max_epochs=1)),
    ("weights", (25, 3), lambda b: setattr(controller(), "weights", b)),
    ("dt", (), lambda b: controller().step(**dict(GOOD, dt=b))),
]


@pytest.mark.parametrize("arg,shape,fn", MASKED_ENTRIES, ids=[e[0] for e in MASKED_ENTRIES])
def test_masked_entries_are_refused_not_read(arg, shape, fn):
    """A numpy.ma array was read through its data, masked entries included (the fast path
    looked at the data pointer only): a value the user marked as missing was used. Now a
    masked entry is refused naming the argument; with nothing masked, the array is taken
    like its data (the same result as the plain array, bit for bit)."""
    data = np.full(shape, 0.001) if shape == () else np.full(shape, 0.5)
    mask = np.zeros(shape, dtype=bool)
    mask.flat[0] = True
    with pytest.raises(ValueError, match=f"^{arg}: a masked array with masked entries"):
        fn(np.ma.masked_array(data, mask=mask))
    unmasked = np.ma.masked_array(data, mask=np.zeros(shape, dtype=bool))
    if arg in ("q", "dt"):
        want = omr.Controller.from_bytes(controller().to_bytes()).step(**dict(GOOD, **{arg: data}))
        got = omr.Controller.from_bytes(controller().to_bytes()).step(**dict(GOOD, **{arg: unmasked}))
        assert np.array_equal(got, want)
    else:
        fn(unmasked)
