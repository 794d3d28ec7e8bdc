"""fbwhq.report.campaign._json_copy (issue 16): a campaign worker's design JSON in one pass, against its reference
``json.loads(json.dumps(_canonical(x)))`` (what a cache hit gives back): the same value at every node, the same
types, the same floats bit for bit and NaN / infinities as the JSON reader's own constant objects."""

from __future__ import annotations

import enum
import json
import math
import struct
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fbwhq.report import campaign


def _same(a, b, path="$"):
    """Strict equality: the same type at every node, floats by their bits (NaN and the infinities by identity: the
    JSON reader's constants), dicts with the same keys in the same order."""
    assert type(a) is type(b), f"{path}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, dict):
        assert list(a) == list(b), f"{path}: keys {list(a)} != {list(b)}"
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        if not math.isfinite(a):
            assert a is b, f"{path}: {a!r} is not the reader's constant"
        assert struct.pack("<d", a) == struct.pack("<d", b), f"{path}: {a!r} != {b!r}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


class _Level(enum.IntEnum):
    ONE = 1


class _Name(str):
    pass


class _Real(float):
    pass


_leaves = st.one_of(
    st.none(), st.booleans(), st.integers(-2 ** 70, 2 ** 70), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5), st.complex_numbers(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True).map(np.float64), st.floats(width=32).map(np.float32),
    st.integers(-2 ** 62, 2 ** 62).map(np.int64), st.booleans().map(np.bool_),
    st.complex_numbers(allow_nan=True).map(np.complex128),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4).map(np.array),
    st.lists(st.complex_numbers(allow_nan=True), max_size=3).map(lambda v: np.array(v, complex)),
    st.sampled_from([_Level.ONE, _Name("q"), _Real(0.5), np.str_("alpha")]))
_keys = st.one_of(st.text(max_size=4), st.integers(-5, 5), st.floats(allow_nan=False), st.booleans(), st.none(),
                  st.just(_Name("k")))
_values = st.recursive(_leaves, lambda kids: st.one_of(st.lists(kids, max_size=4), st.tuples(kids, kids),
                                                      st.dictionaries(_keys, kids, max_size=4)), max_leaves=25)


@settings(max_examples=300, deadline=None)
@given(_values)
def test_json_round_trip_equals_its_reference(x):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _same(campaign._json_round_trip(x), campaign._json_round_trip_reference(x))
        assert json.dumps(campaign._json_round_trip(x)) == json.dumps(campaign._json_round_trip_reference(x))


@pytest.mark.parametrize("bad", [b"bytes", object(), {1: {2}}])
def test_json_round_trip_refuses_what_json_refuses(bad):
    with pytest.raises(TypeError):
        campaign._json_round_trip_reference(bad)
    with pytest.raises(TypeError):
        campaign._json_round_trip(bad)


def test_strict_comparison_can_fail():
    for a, b in ((1, 1.0), ([1.0], (1.0,)), (0.0, -0.0), (float("nan"), float("nan")), ({"a": 1, "b": 2}, {"b": 2, "a": 1})):
        with pytest.raises(AssertionError):
            _same(a, b)


def test_json_copy_of_a_design_is_the_reference():
    """A real design's ``to_dict()`` (case 1a, nominal): the one-pass copy applies (no fallback) and equals the
    reference node by node."""
    from fbwhq.design import design
    from fbwhq.model import load_model

    d = design(load_model("1a"), target="level1").to_dict()
    _same(campaign._json_copy(d), campaign._json_round_trip_reference(d))
