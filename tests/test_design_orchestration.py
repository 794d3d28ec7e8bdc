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


def _orphan_child_pid(path):
    """In a forked child of a throw-away parent: write the child's pid and wait far longer than the test."""
    import os
    import time

    with open(path, "w") as f:
        f.write(str(os.getpid()))
    time.sleep(60)


def _running(pid) -> bool:
    """Alive and not a zombie (an orphan's exit is reaped by whoever adopted it, maybe late)."""
    import os

    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True


def test_forked_child_ends_when_its_parent_is_killed(tmp_path):
    """A child left by a killed command line (SIGTERM/SIGKILL of the parent alone) ends itself."""
    import os
    import signal
    import subprocess
    import sys
    import time

    pidfile = tmp_path / "child.pid"
    code = (f"import sys; sys.path.insert(0, {os.path.dirname(__file__)!r})\n"
            "import test_design_orchestration as t\n"
            "from fbwhq.design import orchestrate as orc\n"
            f"f = orc._Forked(t._orphan_child_pid, {str(pidfile)!r})\n"
            "import time; time.sleep(60)\n")
    parent = subprocess.Popen([sys.executable, "-c", code])
    try:
        for _ in range(600):
            if pidfile.exists() and pidfile.read_text():
                break
            time.sleep(0.1)
        child = int(pidfile.read_text())
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=30)
        for _ in range(100):  # the watcher polls every 0.5 s
            if not _running(child):
                break
            time.sleep(0.1)
        else:
            os.kill(child, signal.SIGKILL)
            raise AssertionError("the forked child outlived its parent by 10 s")
    finally:
        if parent.poll() is None:
            parent.kill()
