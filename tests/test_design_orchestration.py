"""Issue 16 (orch): the design's orchestration -- the forked command-path step against the serial one, the
child-process helper, and the stage timings (docs/json.md ``timings``)."""

import warnings

import pytest

from fbwhq import load_model
from fbwhq.design import design
from fbwhq.design import orchestrate as orc
from fbwhq.errors import FbwhqError
from fbwhq.seed.cases import cg_partner

NOT_REPRODUCIBLE = {"seconds", "timings"}


def _strip(x):
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if k not in NOT_REPRODUCIBLE}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


@pytest.fixture(scope="module")
def pair_2e():
    m = load_model("2e")
    p = cg_partner(m)
    return design(m, "level1", "auto", cg_partner=p), design(m, "level1", "auto", cg_partner=p, parallel=True)


def test_parallel_command_path_gives_the_serial_result_on_2e(pair_2e):
    """The command path computed in a forked child beside the checks (the reference: the same step in this
    process after them) gives the same JSON, every number bit for bit, apart from the timings."""
    serial, forked = pair_2e
    assert serial.command_path is not None and serial.command_path["applied"]
    assert _strip(forked.to_dict()) == _strip(serial.to_dict())
    assert forked.target_met == serial.target_met and forked.reasons == serial.reasons


def test_timings_are_the_stages_in_order(pair_2e):
    serial, forked = pair_2e
    for r in (serial, forked):
        keys = list(r.timings)
        assert keys == [k for k in orc.STAGES if k in keys]
        assert all(isinstance(v, float) and v >= 0.0 for v in r.timings.values())
        assert r.to_dict()["timings"] == r.timings
    assert "command_path" in serial.timings and "command_path_wait" not in serial.timings
    assert {"command_path", "command_path_wait"} <= set(forked.timings)
    assert "robust_choice" not in serial.timings  # design() defaults to robust=False


def _warn_and_add(a, b):
    warnings.warn(f"child warning {a}", RuntimeWarning, stacklevel=1)
    return a + b


def _raise_fbwhq(x):
    raise FbwhqError(f"x = {x!r}: expected something else")


def _child_dies(x):
    import os

    if os.getpid() != x:  # in the child only: no answer sent, the parent computes it itself
        os._exit(3)
    return "computed here"


def test_forked_answer_and_warnings_come_back():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert orc._Forked(_warn_and_add, 2, 3).result() == 5
    assert [str(w.message) for w in caught] == ["child warning 2"]
    assert caught[0].category is RuntimeWarning


def test_forked_fbwhq_error_is_raised_here():
    with pytest.raises(FbwhqError, match="x = 7"):
        orc._Forked(_raise_fbwhq, 7).result()


def test_forked_child_that_dies_is_computed_here():
    import os

    assert orc._Forked(_child_dies, os.getpid()).result() == "computed here"


def test_forked_close_before_result_ends_the_child():
    import os
    import time

    f = orc._Forked(time.sleep, 30)
    pid = f.pid
    f.close()
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, 0)  # reaped
