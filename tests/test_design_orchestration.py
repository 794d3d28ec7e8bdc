"""Issue 16 (orch): the stage timings of one design (docs/json.md ``timings``, ``fbwhq.design.orchestrate.STAGES``).

(A forked command-path step beside the checks was built and measured this session: on a quiet 2-core machine
`fbwhq design 2e` took 2.75-2.83 s forked against 2.65-2.85 s serial once the command path itself was 3-4x
faster, so it was removed: one way through the code.)"""

import pytest

from fbwhq import load_model
from fbwhq.design import design
from fbwhq.design import orchestrate as orc
from fbwhq.seed.cases import cg_partner


@pytest.fixture(scope="module")
def nominal_2e():
    m = load_model("2e")
    return design(m, "level1", "auto", cg_partner=cg_partner(m))


def test_timings_are_the_stages_in_order(nominal_2e):
    r = nominal_2e
    keys = list(r.timings)
    assert keys == [k for k in orc.STAGES if k in keys]
    assert all(isinstance(v, float) and v >= 0.0 for v in r.timings.values())
    assert r.to_dict()["timings"] == r.timings
    assert {"setup", "attempts", "assembly", "step_responses", "robustness", "manoeuvre", "command_path"} <= set(keys)
    assert "robust_choice" not in r.timings  # design() defaults to robust=False
    assert r.command_path is not None and r.command_path["applied"]


def test_timings_without_checks_stop_at_the_assembly():
    r = design(load_model("2e"), "level1", "lqr", checks=False)
    assert list(r.timings) == ["setup", "attempts", "assembly"]
