"""reset() returns the whole adaptive state to as-constructed, dormancy bookkeeping included
(omr-core's Controller::reset): after steps that put neurons to sleep and place new ones,
a reset controller saves the same bytes as a fresh one and continues bit-identically."""

import numpy as np
import pytest

import omr

from test_persist import drive, same_bits

CONFIGS = [
    dict(neurons=25),                                                         # defaults: dormancy on
    dict(neurons=400, dormancy=omr.Dormancy(activation_threshold=0.2), seed=9),
    dict(neurons=100, dtype="float32"),
]


@pytest.mark.parametrize("cfg", CONFIGS)
def test_reset_is_a_fresh_controller(cfg):
    fresh = omr.Controller(**cfg)
    a = omr.Controller(**cfg)
    drive(a, 400, seed=1)
    assert a.to_bytes() != fresh.to_bytes()
    a.reset()
    assert a.to_bytes() == fresh.to_bytes()
    assert a.awake == fresh.awake and a.elapsed == 0.0
    assert same_bits(drive(a, 300, seed=2), drive(fresh, 300, seed=2))
    for name in ("centers", "widths", "weights"):
        assert same_bits(getattr(a, name), getattr(fresh, name)), name
    assert a.to_bytes() == fresh.to_bytes()
