"""`Controller.config`, built from omr-core's one list of the configuration's fields: the
defaults that the signature and the docstring state agree with the controller they build,
the classes' defaults agree with its options, and the saved format (which goes through that
list) still reads and writes, byte for byte, blobs saved by the build before it did.

The two fixtures were written by the build at aea0bc6 (the field-by-field writer): a
default controller and one with every kind of field changed, each after 50 steps."""

import ast
import inspect
import math
import re
from pathlib import Path

import numpy as np
import pytest

import omr

FIXTURES = Path(__file__).parent / "fixtures"

# Keys of `Controller.config`, in omr-core's declaration order (config.rs).
TOP = [
    "kd", "lam", "gamma", "zeta", "eps_n", "d_b", "boundary_layer", "w_max", "input_scale",
    "width", "center_range", "seed", "dt_max", "dt_policy", "leak_to_prior", "pd",
    "divergence", "dormancy",
]


def test_keys_in_declaration_order():
    c = omr.Controller().config
    assert list(c) == TOP
    assert list(c["pd"]) == ["kp", "kv", "fade"]
    assert list(c["dormancy"]) == [
        "activation_threshold", "sleep_after", "wake_checks", "novelty_threshold",
        "s_floor", "width_factor", "min_width", "max_width",
    ]
    assert c["divergence"] is None
    assert isinstance(c["seed"], int) and isinstance(c["dormancy"]["wake_checks"], int)


def test_signature_defaults_are_the_built_controllers():
    config = omr.Controller().config
    params = inspect.signature(omr.Controller).parameters
    checked = 0
    for name, p in params.items():
        if name in config and isinstance(p.default, (int, float)) and p.default is not Ellipsis:
            assert config[name] == p.default, name
            checked += 1
    assert checked == 5  # zeta, eps_n, d_b, boundary_layer, seed


def _doc_default(doc, name):
    """The default a `- `name`: ... (default)` line of the docstring states."""
    m = re.search(rf"^\s*- `{name}`: [^\n]* \((?:None: )?(?P<v>\([^)]*\)|[^;:)]+)[^\n]*\)\.?$", doc, re.M)
    assert m, name
    v = m.group("v").strip()
    return math.inf if v == "inf" else ast.literal_eval(v)


def test_docstring_defaults_are_the_built_controllers():
    config = omr.Controller().config
    doc = omr.Controller.__doc__
    for name in ["kd", "lam", "gamma", "zeta", "eps_n", "d_b", "boundary_layer", "w_max"]:
        want = _doc_default(doc, name)
        got = config[name]
        assert (tuple(float(x) for x in want) if isinstance(want, tuple) else want) == got, name


def test_option_classes_defaults_are_the_built_controllers():
    config = omr.Controller().config
    pd = omr.PdAssist()
    assert config["pd"] == {"kp": pd.kp, "kv": pd.kv, "fade": pd.fade}
    d = omr.Dormancy()
    assert config["dormancy"] == {k: getattr(d, k) for k in config["dormancy"]}
    off = omr.Controller(pd=None, dormancy=None).config
    assert off["pd"] is None and off["dormancy"] is None


def test_a_float32_controller_shows_its_own_values():
    c = omr.Controller(dtype="float32", zeta=0.01).config
    assert c["zeta"] == float(np.float32(0.01)) != 0.01


def test_the_config_is_a_new_dict_each_time():
    ctrl = omr.Controller()
    ctrl.config["zeta"] = 99.0
    ctrl.config["pd"]["fade"] = 99.0
    assert ctrl.config["zeta"] == 0.01 and ctrl.config["pd"]["fade"] == 10.0


@pytest.mark.parametrize("name", ["default", "custom"])
def test_blobs_saved_before_still_round_trip_byte_for_byte(name):
    blob = (FIXTURES / f"controller_v1_{name}.bin").read_bytes()
    ctrl = omr.Controller.from_bytes(blob)
    assert ctrl.to_bytes() == blob
    assert ctrl.elapsed == pytest.approx(0.05, abs=1e-6)


def test_the_custom_blob_holds_what_was_asked():
    c = omr.Controller.from_bytes((FIXTURES / "controller_v1_custom.bin").read_bytes())
    assert c.dtype == "float32"
    f = lambda *xs: tuple(float(np.float32(x)) for x in xs)  # noqa: E731
    cfg = c.config
    assert cfg["kd"] == f(150, 160, 70) and cfg["lam"] == f(0.4, 0.6, 0.7) and cfg["gamma"] == f(10, 20, 30)
    assert [cfg[k] for k in ["zeta", "eps_n", "d_b", "boundary_layer", "w_max"]] == list(f(0.02, 0.25, 3.0, 0.01, 80.0))
    assert cfg["input_scale"] == f(*np.linspace(0.5, 1.6, 12))
    assert cfg["seed"] == 1234567 and cfg["pd"] is None and cfg["divergence"] is None
    assert cfg["dormancy"]["wake_checks"] == 7 and cfg["dormancy"]["min_width"] == f(0.5)[0]
    assert cfg["dormancy"]["max_width"] == omr.Dormancy().max_width
