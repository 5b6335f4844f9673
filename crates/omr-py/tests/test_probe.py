"""A hostile probe of the whole Python API: every argument of every entry point gets every
value of a zoo of wrong and extreme inputs, one at a time (the other arguments valid).

What broke (issue 13, items 4, 5 and 9): such inputs reached a Rust panic
(`PanicException`, which `except Exception` does not catch), were reinterpreted instead of
refused (datetimes as day counts, strings as numbers, complex without its imaginary part),
or were refused with a message naming another argument (`kd = 1e300` blamed `q_d`,
`Simulator.step(1e300)` named `wrench`). The rules checked here, for each probe:

- the call either succeeds or raises TypeError / ValueError (whose message starts with the
  argument's name, or a field or entry of it: `wheels.lx`, `tau[0]`), omr.OmrError, a
  MemoryError naming the argument (a broadcast view of 10^12 entries), or the probe's own
  exception raised from its `__float__` / `__array__` (which must come out
  unchanged); nothing else (no PanicException, no SystemError, no OverflowError);
- a refused call on a Controller or Simulator leaves it byte-for-byte as it was
  (`to_bytes`, an independent serialization of the whole state)."""

import datetime
import decimal
import fractions
import math

import numpy as np
import pytest

import omr


class Boom(Exception):
    """Raised by the probe values' own conversion methods."""


class RaisingFloat:
    def __float__(self):
        raise Boom("from __float__")


class RaisingArray:
    def __array__(self, dtype=None, copy=None):
        raise Boom("from __array__")


class WeirdArray:
    """`__array__` returning something that is not an array."""

    def __array__(self, dtype=None, copy=None):
        return "not an array"


class Bad3:
    """A sequence whose `__len__` lies."""

    def __len__(self):
        return 3

    def __getitem__(self, i):
        raise IndexError(i)


ZOO = {
    "None": None, "True": True, "nan": math.nan, "inf": math.inf, "-inf": -math.inf,
    "1e300": 1e300, "-1e300": -1e300, "denormal": 5e-324, "zero": 0, "-1": -1, "2**64": 2**64,
    "2**1100": 2**1100, "str": "1.5", "bytes": b"1", "complex": 1 + 1j, "datetime64": np.datetime64("2020-01-01"),
    "timedelta64": np.timedelta64(5, "s"), "object": object(), "empty list": [], "nested empty": [[]],
    "dict": {"a": 1}, "Fraction": fractions.Fraction(1, 3), "Decimal nan": decimal.Decimal("nan"),
    "f32 nan": np.float32("nan"), "int64 max": np.iinfo(np.int64).max, "uint64 max": np.uint64(2**64 - 1),
    "0-d nan": np.array(math.nan), "raising float": RaisingFloat(), "raising array": RaisingArray(),
    "weird array": WeirdArray(), "lying sequence": Bad3(), "date": datetime.date(2020, 1, 1),
    "3 nan": [math.nan] * 3, "3 huge": [1e300] * 3, "3 str": ["1", "2", "3"], "3 complex": [1j, 0, 0],
    "3 bool": [True, False, True], "3 datetime": np.zeros(3, "datetime64[D]"), "3 object": np.array([1, 2, 3], dtype=object),
    "3 f16": np.ones(3, np.float16), "3 big-endian": np.ones(3, ">f8"), "3 uint8": np.ones(3, np.uint8),
    "(3,1)": np.ones((3, 1)), "(1,3)": np.ones((1, 3)), "4": np.ones(4), "2": np.ones(2),
    "non-contiguous": np.ones(6)[::2], "read-only": np.ones(3), "(0,)": np.ones(0), "(12,)": np.ones(12),
    "(25,)": np.ones(25), "(25,3)": np.ones((25, 3)), "(25,12)": np.ones((25, 12)), "(20,12) nan": np.full((20, 12), math.nan),
    "masked": np.ma.masked_array([1.0, 2.0, 3.0], mask=[0, 1, 0]), "memoryview": memoryview(b"abc"),
    "bytearray": bytearray(b"\x00" * 8), "bad blob": b"OMR" + b"\x00" * 40, "str name": "../x", "long str": "x" * 10_000,
    # Views that cost numpy nothing but would need terabytes copied (or a Python object
    # per entry): refused by shape, or a MemoryError naming the argument, never an abort.
    "huge broadcast": np.broadcast_to(1.0, (10**12,)), "huge 2-D broadcast": np.broadcast_to(1.0, (10**11, 12)),
    "huge int broadcast": np.broadcast_to(np.int64(1), (10**11, 12)),
}
ZOO["read-only"].flags.writeable = False

GOOD = dict(q=(0.0, 0.0, 0.1), v=(0.1, 0.0, 0.0), q_d=(0.2, 0.1, 0.0), dq_d=(0.1, 0.0, 0.0),
            ddq_d=(0.0, 0.0, 0.0), dt=0.001)
ROBOT = omr.Robot.preset("walker")
X = np.random.default_rng(0).uniform(-1, 1, (20, 12))
TAU = np.ones((20, 3))


def controller():
    c = omr.Controller(neurons=25)
    c.step(**GOOD)
    return c


def simulator():
    s = omr.Simulator(ROBOT)
    s.step((1.0, 0.0, 0.0))
    return s


# (entry, argument name the message must start with, call taking the probe value, object whose
# state must not change when the call is refused or None)
def entries():
    out = []
    for kw in ("neurons", "kd", "lam", "gamma", "zeta", "eps_n", "d_b", "boundary_layer", "w_max", "input_scale",
               "pd", "dormancy", "seed", "dtype"):
        out.append((f"Controller({kw})", kw, (lambda kw: lambda b, _: omr.Controller(**{kw: b}))(kw), None))
    for kw in ("kp", "kv", "fade"):
        out.append((f"PdAssist({kw})", kw, (lambda kw: lambda b, _: omr.PdAssist(**{kw: b}))(kw), None))
    for kw in ("activation_threshold", "sleep_after", "wake_checks", "novelty_threshold", "s_floor", "width_factor",
               "min_width", "max_width"):
        out.append((f"Dormancy({kw})", kw, (lambda kw: lambda b, _: omr.Dormancy(**{kw: b}))(kw), None))
    for kw in GOOD:
        out.append((f"Controller.step({kw})", kw, (lambda kw: lambda b, c: c.step(**dict(GOOD, **{kw: b})))(kw), controller))
    out.append(("Controller.step(out)", "out", lambda b, c: c.step(*GOOD.values(), b), controller))
    for attr in ("centers", "widths", "weights"):
        out.append((f"Controller.{attr} =", attr, (lambda a: lambda b, c: setattr(c, a, b))(attr), controller))
    out.append(("Controller.from_network", "network", lambda b, _: omr.Controller.from_network(b), None))
    out.append(("Controller.from_bytes", "data", lambda b, _: omr.Controller.from_bytes(b), None))
    # An X with another row count than tau is refused naming tau ("has 20 rows but X has 25").
    out.append(("fit(X)", ("X", "tau"), lambda b, _: omr.fit(b, TAU, max_epochs=1), None))
    out.append(("fit(tau)", "tau", lambda b, _: omr.fit(X, b, max_epochs=1), None))
    for kw in ("neurons", "dtype", "centers", "seed", "center_range", "kmeans_iterations", "width", "width_factor",
               "input_scale", "ridge", "learning_rate", "max_epochs", "target_error"):
        out.append((f"fit({kw})", kw, (lambda kw: lambda b, _: omr.fit(X, TAU, **{"max_epochs": 1, kw: b}))(kw), None))
    for kw in ("name", "mass", "inertia", "footprint", "wheels", "wheel", "motor", "ground", "payload"):
        out.append((f"Robot({kw})", kw, (lambda kw: lambda b, _: omr.Robot(**{kw: b}))(kw), None))
    out.append(("Robot.preset", "name", lambda b, _: omr.Robot.preset(b), None))
    out.append(("Robot.from_toml", "text", lambda b, _: omr.Robot.from_toml(b), None))
    out.append(("Robot.from_bytes", "data", lambda b, _: omr.Robot.from_bytes(b), None))
    out.append(("Simulator(robot)", "robot", lambda b, _: omr.Simulator(b), None))
    for kw in ("dt", "friction", "seed"):
        out.append((f"Simulator({kw})", kw, (lambda kw: lambda b, _: omr.Simulator(ROBOT, **{kw: b}))(kw), None))
    out.append(("Simulator.step", "tau", lambda b, s: s.step(b), simulator))
    for kw in ("q", "v"):
        out.append((f"Simulator.reset({kw})", kw, (lambda kw: lambda b, s: s.reset(**{kw: b}))(kw), simulator))
    out.append(("Simulator.from_bytes", "data", lambda b, _: omr.Simulator.from_bytes(b), None))
    # A dict source is named by its own field paths: the probe dict {"a": 1} by `a`.
    out.append(("Scenario", ("source", "a"), lambda b, _: omr.Scenario(b), None))
    out.append(("Scenario dict duration", "duration",
                lambda b, _: omr.Scenario({"name": "x", "robot": "walker", "duration": b,
                                           "reference": {"type": "circle", "radius": 1.0, "period": 10.0}}), None))
    out.append(("Scenario.reference", "t", lambda b, _: omr.Scenario("paper-fig4").reference(b), None))
    out.append(("Scenario.simulator", "seed", lambda b, _: omr.Scenario("paper-fig4").simulator(b), None))
    out.append(("Scenario.from_bytes", "data", lambda b, _: omr.Scenario.from_bytes(b), None))
    out.append(("simulate(scenario)", ("scenario", "a"), lambda b, _: omr.simulate(b, duration=0.01), None))
    out.append(("simulate(controller)", "controller", lambda b, _: omr.simulate("paper-fig4", controller=b, duration=0.01), None))
    for kw in ("seed", "duration", "sample_rate"):
        out.append((f"simulate({kw})", kw,
                    (lambda kw: lambda b, _: omr.simulate("paper-fig4", **{"duration": 0.01, kw: b}))(kw), None))
    out.append(("simulate_many(jobs)", "jobs", lambda b, _: omr.simulate_many(b, duration=0.01), None))
    out.append(("simulate_many(jobs[0])", "jobs[0]", lambda b, _: omr.simulate_many([b], duration=0.01), None))
    for i, field in enumerate(("scenario", "controller", "seed", "overrides")):
        job = ["paper-fig4", "pd", 1, None]
        out.append((f"simulate_many(jobs[0].{field})", f"jobs[0].{field}",
                    (lambda i, job: lambda b, _: omr.simulate_many([(*job[:i], b, *job[i + 1:])], duration=0.01))(i, job),
                    None))
    for kw in ("workers", "duration", "sample_rate"):
        out.append((f"simulate_many({kw})", kw,
                    (lambda kw: lambda b, _: omr.simulate_many([("paper-fig4", "pd")], **{"duration": 0.01, kw: b}))(kw),
                    None))
    return out


ENTRIES = entries()


def names_the_argument(msg, arg):
    head = msg.split(":", 1)[0]
    return any(head == a or head.startswith((f"{a}.", f"{a}[")) for a in ((arg,) if isinstance(arg, str) else arg))


@pytest.mark.parametrize("entry,arg,call,make", ENTRIES, ids=[e[0] for e in ENTRIES])
def test_every_probe_is_accepted_or_refused_naming_the_argument(entry, arg, call, make):
    problems = []
    for kind, value in ZOO.items():
        obj = make() if make else None
        before = obj.to_bytes() if obj is not None else None
        try:
            call(value, obj)
        except Boom:
            pass  # the probe's own exception, unchanged
        except (TypeError, ValueError) as e:
            if type(e).__name__ == "PanicException" or not names_the_argument(str(e), arg):
                problems.append(f"{kind}: {type(e).__name__}: {e}"[:300])
            if obj is not None and obj.to_bytes() != before:
                problems.append(f"{kind}: refused but the object changed")
        except omr.OmrError:
            if obj is not None and obj.to_bytes() != before:
                problems.append(f"{kind}: refused but the object changed")
        except MemoryError as e:
            if not names_the_argument(str(e), arg):
                problems.append(f"{kind}: MemoryError: {e}"[:300])
        except BaseException as e:  # noqa: BLE001 -- PanicException, SystemError, OverflowError, ...
            problems.append(f"{kind}: {type(e).__module__}.{type(e).__name__}: {e}"[:300])
    assert not problems, f"{entry}:\n" + "\n".join(problems)


def test_deleting_an_attribute_is_an_attribute_error_and_changes_nothing():
    c = controller()
    before = c.to_bytes()
    for attr in ("centers", "widths", "weights", "neurons", "dtype"):
        with pytest.raises(AttributeError):
            delattr(c, attr)
    assert c.to_bytes() == before


def test_none_assigned_to_an_array_attribute_is_a_type_error_naming_it():
    """`ctrl.weights = None` said "weights: cannot be deleted" (an AttributeError): None is
    a value of the wrong kind, not a deletion."""
    c = controller()
    before = c.to_bytes()
    for attr in ("centers", "widths", "weights"):
        with pytest.raises(TypeError, match=f"^{attr}: "):
            setattr(c, attr, None)
    assert c.to_bytes() == before


CYCLES = """
import omr
d = {"name": "x", "robot": "walker"}
d["reference"] = d
l = []
l.append(l)
deep = 1.0
for _ in range(100_000):
    deep = [deep]
cases = [
    ("reference", lambda: omr.Scenario(d)),
    ("footprint", lambda: omr.Robot(footprint=l)),
    ("payload", lambda: omr.Robot(payload={"mass": 1.0, "offset": deep})),
    ("reference", lambda: omr.simulate({"name": "x", "robot": "walker", "duration": 1.0, "reference": d})),
    ("source", lambda: omr.Scenario("x = " + "[" * 200_000 + "]" * 200_000)),
]
for name, call in cases:
    try:
        call()
    except ValueError as e:
        assert str(e).split(":")[0].split(".")[0].split("[")[0] == name and (
            "levels deep" in str(e) or "recursion" in str(e)), str(e)[:200]
    else:
        raise AssertionError(name + ": accepted")
print("all refused")
"""


def test_self_containing_and_very_deep_data_is_refused_not_a_crash():
    """A dict or list that contains itself (or one nested 100 000 deep) given as scenario or
    robot data recursed in Rust until the stack overflowed: a segmentation fault that killed
    the interpreter (found by a fuzz of mutated scenario dicts). Nesting is now bounded
    (32 levels, far beyond any scenario) and refused naming the field. Run in a child
    process, so that a crash is a failure of this test rather than the end of the run."""
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-c", CYCLES], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "all refused" in r.stdout, (r.returncode, r.stdout, r.stderr[-2000:])


MUTATED_DICTS = r'''
import copy, math, random, re, sys, tomllib
import numpy as np
import omr

rnd = random.Random(int(sys.argv[1]))
SCENARIO = tomllib.loads(omr.Scenario("wheel-fault").to_toml())
ROBOT = omr.Robot.preset("walker").to_dict()


def leaves():
    # Made anew for each use, so that a mutation never puts a dict inside itself by accident
    # (that case has its own test).
    return [None, True, 0, -1, 2**64, 1e300, -1e300, math.nan, math.inf, 5e-324, "", "x", "1e3", "../x",
            [], [1, 2, 3, 4, 5], [math.nan], {}, {"kind": "zzz"}, {"type": "zzz"}, np.float32(1), np.int8(-3),
            np.array([1.0, 2.0]), np.array(["a"]), np.bool_(True), [[1, 2], [3]]]


def paths(d, prefix=()):
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for k, v in items:
        yield prefix + (k,)
        yield from paths(v, prefix + (k,))


def mutate(d):
    d = copy.deepcopy(d)
    ps = list(paths(d))
    for _ in range(rnd.randint(1, 3)):
        *head, last = rnd.choice(ps)
        cur = d
        try:
            for k in head:
                cur = cur[k]
            if rnd.random() < 0.1 and isinstance(cur, dict):
                cur.pop(last, None)
            else:
                cur[last] = rnd.choice(leaves())
        except (KeyError, IndexError, TypeError, ValueError):
            pass
    return d


NAMED = re.compile(r"^[A-Za-z_][\w]*(?:\.[\w-]+|\[\d+\])*: ")
for i in range(int(sys.argv[2])):
    scenario = rnd.random() < 0.5
    d = mutate(SCENARIO if scenario else ROBOT)
    try:
        if scenario:
            s = omr.Scenario(d)
            if rnd.random() < 0.03:
                omr.simulate(s, controller="pd", duration=0.02)
        else:
            omr.Robot(**d)
    except (TypeError, ValueError) as e:
        msg = str(e)
        assert type(e).__name__ != "PanicException", msg
        assert NAMED.match(msg) or "unexpected keyword argument" in msg, (i, msg[:300])
    except omr.OmrError:
        pass
print("ok")
'''


@pytest.mark.parametrize("seed", [1, 2])
def test_mutated_scenario_and_robot_dicts_are_refused_naming_a_field(seed):
    """1 500 scenario and robot dicts, each a built-in one with one to three values replaced
    by a wrong or extreme one (or removed): each is accepted or refused with TypeError or
    ValueError starting with a field path (`reference.radius: `, `wheels.lx: `), never a
    crash. The fuzz that found the self-containing-dict segfault, bounded; in a child
    process, so that a crash fails this test instead of ending the run."""
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-c", MUTATED_DICTS, str(seed), "1500"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", (r.returncode, r.stdout[-500:], r.stderr[-3000:])
