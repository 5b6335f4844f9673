"""to_bytes / from_bytes, pickle and copy round trips are bit-exact (the restored controller
continues with bit-identical steps); a corrupted or foreign blob is refused."""

import copy
import pickle

import numpy as np
import pytest

import omr


def drive(ctrl, steps, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        q = rng.uniform(-1, 1, 3)
        out.append(ctrl.step(q, rng.uniform(-1, 1, 3), q + rng.normal(0, 0.3, 3), rng.uniform(-1, 1, 3),
                             rng.uniform(-1, 1, 3), 0.002))
    return np.array(out)


CONFIGS = [
    dict(neurons=25),                                      # PD assist and dormancy on (defaults)
    dict(neurons=100, pd=None, dormancy=None, w_max=5.0),
    dict(neurons=50, dtype="float32"),
    dict(neurons=400, dormancy=omr.Dormancy(activation_threshold=0.2), seed=9),
]


def same_bits(a, b):
    return np.array_equal(np.asarray(a).view(np.uint8), np.asarray(b).view(np.uint8))


@pytest.mark.parametrize("cfg", CONFIGS)
@pytest.mark.parametrize("how", ["bytes", "pickle", "copy", "deepcopy"])
def test_round_trip_continues_bit_identically(cfg, how):
    a = omr.Controller(**cfg)
    drive(a, 150, seed=1)
    if how == "bytes":
        b = omr.Controller.from_bytes(a.to_bytes())
    elif how == "pickle":
        b = pickle.loads(pickle.dumps(a, protocol=pickle.HIGHEST_PROTOCOL))
    elif how == "copy":
        b = copy.copy(a)
    else:
        b = copy.deepcopy(a)
    assert b.neurons == a.neurons and b.dtype == a.dtype
    for name in ("centers", "widths", "weights"):
        assert same_bits(getattr(a, name), getattr(b, name)), name
    assert b.elapsed == a.elapsed
    assert b.to_bytes() == a.to_bytes()
    assert same_bits(drive(a, 100, seed=2), drive(b, 100, seed=2))
    assert same_bits(a.weights, b.weights)
    # reset goes back to the same prior on both
    a.reset()
    b.reset()
    assert same_bits(a.weights, b.weights) and a.elapsed == b.elapsed == 0.0


def test_configuration_travels_with_the_blob():
    a = omr.Controller(neurons=25, kd=(10, 20, 30), lam=(1, 2, 3), gamma=(5, 6, 7), zeta=0.2, eps_n=0.1, d_b=0.3,
                       boundary_layer=0.2, w_max=7.0, input_scale=np.linspace(0.1, 1.2, 12),
                       pd=omr.PdAssist(kp=(1, 2, 3), kv=(4, 5, 6), fade=2.0), dormancy=None, seed=5)
    b = omr.Controller.from_bytes(a.to_bytes())
    # the same steps from a fresh state prove the gains were restored, not just the weights
    assert same_bits(drive(a, 50, 3), drive(b, 50, 3))
    c = omr.Controller(neurons=25, pd=None, dormancy=None, seed=5)
    c.weights, c.centers, c.widths = b.weights, b.centers, b.widths
    assert not np.allclose(drive(b, 5, 4), drive(c, 5, 4))


def test_corrupted_blobs_are_refused():
    a = omr.Controller(neurons=25)
    drive(a, 20, 0)
    blob = a.to_bytes()
    rng = np.random.default_rng(0)
    positions = sorted(set(rng.integers(0, len(blob), 60).tolist()) | {0, 5, 7, 8, len(blob) - 1})
    for i in positions:
        bad = bytearray(blob)
        bad[i] ^= 0x10
        with pytest.raises(ValueError, match="^data"):
            omr.Controller.from_bytes(bytes(bad))
    for n in (0, 3, 10, len(blob) - 1):
        with pytest.raises(ValueError, match="^data"):
            omr.Controller.from_bytes(blob[:n])
    with pytest.raises(ValueError, match="^data"):
        omr.Controller.from_bytes(blob + b"\0")
    with pytest.raises(TypeError, match="^data"):
        omr.Controller.from_bytes("not bytes")  # type: ignore[arg-type]


def test_a_blob_with_a_valid_crc_but_a_bad_value_is_refused():
    """Corruption that a CRC does not catch (a rewritten blob) still meets the checks."""
    import struct
    import zlib

    a = omr.Controller(neurons=25)
    blob = bytearray(a.to_bytes())
    # The first config field (kd[0]) starts after magic(5) + version(2) + scalar(1) + K(4).
    blob[12:20] = struct.pack("<d", -1.0)
    blob[-4:] = struct.pack("<I", zlib.crc32(bytes(blob[:-4])))
    with pytest.raises(ValueError, match="^data.*kd"):
        omr.Controller.from_bytes(bytes(blob))


def test_other_objects_pickle():
    for obj in (omr.PdAssist(kp=(1, 2, 3)), omr.Dormancy(sleep_after=1.5), omr.Robot.preset("youbot"),
                omr.Robot(mass=12.0)):
        assert pickle.loads(pickle.dumps(obj)) == obj
    sc = omr.Scenario("figure-eight")
    sc2 = pickle.loads(pickle.dumps(sc))
    assert sc2.name == sc.name and sc2.to_toml() == sc.to_toml()
    for t in (0.0, 1.3, 7.7):
        assert all(np.array_equal(x, y) for x, y in zip(sc.reference(t), sc2.reference(t)))


# omr-core's format v2 carries the dormancy bookkeeping (v1 marked every neuron used on a
# load, so this was a strict xfail until then).
def test_round_trip_of_a_fresh_dormant_controller_runs_identically():
    a = omr.Controller(neurons=25)
    b = pickle.loads(pickle.dumps(a))
    ra = omr.simulate("paper-fig4", controller=a, seed=1, duration=0.5)
    rb = omr.simulate("paper-fig4", controller=b, seed=1, duration=0.5)
    assert np.array_equal(ra.q, rb.q)


def test_round_trip_of_a_fresh_plain_controller_runs_identically():
    a = omr.Controller(neurons=25, dormancy=None)
    b = pickle.loads(pickle.dumps(a))
    ra = omr.simulate("paper-fig4", controller=a, seed=1, duration=0.5)
    rb = omr.simulate("paper-fig4", controller=b, seed=1, duration=0.5)
    assert np.array_equal(ra.q, rb.q) and np.array_equal(a.weights, b.weights)
