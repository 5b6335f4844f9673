"""Robot and Scenario pickles carried their TOML text bare: of 4 456 single-bit flips of
such pickles, 502 loaded silently as a *different* robot or scenario. They now carry the
text in a versioned, length-prefixed, CRC-32-checked envelope (like the controller's and
the simulator's blobs): every single-bit flip of the whole pickle is refused or (where
the bit is pickle framing that does not matter) loads the very same object."""

import pickle
import struct
import zlib

import pytest

import omr


def flips(blob):
    for i in range(len(blob) * 8):
        b = bytearray(blob)
        b[i // 8] ^= 1 << (i % 8)
        yield i // 8, bytes(b)


def sweep(obj, same):
    """Every single-bit flip of `pickle.dumps(obj)`: (refused, loaded-equal, other, total).

    `other` counts flips of pickle's own framing (outside the envelope) that make
    `pickle.loads` return something that is not an object of this class at all (e.g. a
    STOP opcode moved up returns the `from_bytes` function or the bytes argument): pickle
    has no integrity check of its own, and such a result cannot pass for a robot. What may
    never happen is an object of the class that differs from the original."""
    data = pickle.dumps(obj)
    inner = obj.to_bytes()
    start = data.find(inner)
    assert start > 0, "the envelope is inside the pickle"
    refused = equal = other = 0
    for at, bad in flips(data):
        inside = start <= at < start + len(inner)
        try:
            got = pickle.loads(bad)
        except Exception as e:  # noqa: BLE001 -- any refusal is fine outside the envelope
            if inside:
                # Inside the envelope: our own refusal, naming the argument.
                assert isinstance(e, ValueError) and str(e).startswith("data:"), (at, repr(e))
            refused += 1
            continue
        assert not inside, f"a flip inside the envelope (byte {at}) was accepted"
        if type(got) is not type(obj):
            other += 1
            continue
        assert same(got, obj), f"bit flip at byte {at} loaded a different object"
        equal += 1
    return refused, equal, other, len(data) * 8


def test_every_bit_flip_of_a_robot_pickle_is_refused():
    robot = omr.Robot(mass=93.5, wheels={"kind": "mecanum", "lx": 0.25, "ly": 0.22})
    refused, equal, other, total = sweep(robot, lambda a, b: a == b)
    assert refused + equal + other == total and refused > 0.95 * total, (refused, equal, other, total)


@pytest.mark.parametrize("name", ["paper-fig4", "wheel-fault"])
def test_every_bit_flip_of_a_scenario_pickle_is_refused(name):
    sc = omr.Scenario(name)
    refused, equal, other, total = sweep(sc, lambda a, b: a.to_toml() == b.to_toml())
    assert refused + equal + other == total and refused > 0.95 * total, (refused, equal, other, total)


def test_the_envelope_layout_is_checked_independently():
    """magic, version (u16), length (u32), text, CRC-32 of everything before: recomputed here
    with zlib, so the format is the documented one and not only self-consistent."""
    robot = omr.Robot.preset("walker")
    blob = robot.to_bytes()
    magic = b"OMRROBOT"
    assert blob.startswith(magic)
    version, n = struct.unpack_from("<HI", blob, len(magic))
    text = blob[len(magic) + 6:len(magic) + 6 + n]
    assert version == 1 and text.decode() == robot.to_toml()
    assert struct.unpack("<I", blob[-4:])[0] == zlib.crc32(blob[:-4])
    assert omr.Robot.from_bytes(blob) == robot
    # A forged envelope with a valid CRC but another magic, a wrong length, or trailing bytes.
    for forged in [b"OMRSCENE" + blob[len(magic):-4],
                   blob[:len(magic) + 2] + struct.pack("<I", n + 1) + blob[len(magic) + 6:-4],
                   blob[:-4] + b"x"]:
        resealed = forged + struct.pack("<I", zlib.crc32(forged))
        with pytest.raises(ValueError, match="^data:"):
            omr.Robot.from_bytes(resealed)
    for cut in range(len(blob)):
        with pytest.raises(ValueError, match="^data:"):
            omr.Robot.from_bytes(blob[:cut])


def test_scenario_round_trip_and_wrong_type():
    sc = omr.Scenario("paper-fig4")
    again = omr.Scenario.from_bytes(sc.to_bytes())
    assert again.to_toml() == sc.to_toml()
    with pytest.raises(ValueError, match="^data:"):
        omr.Scenario.from_bytes(omr.Robot.preset("walker").to_bytes())
    with pytest.raises(TypeError, match="^data:"):
        omr.Scenario.from_bytes("paper-fig4")  # type: ignore[arg-type]
