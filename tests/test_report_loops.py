"""The report's loop figure (issue 17: Bode and Nichols of each loop broken at an actuator input, margins marked)
is drawn from the loop the design was gated on and whose margins it reports (``DesignResult.loop``, stored in the
design's JSON as ``loop_at_inputs``: actuators, washouts, sensors and delays included), for a design run in this
process and for one from the design cache or a worker alike (session 6: the figure was drawn only for a design run
in-process, and then from the bare airframe + gains loop, whose margins differ from the reported ones)."""

import json
import math

import pytest

pytest.importorskip("matplotlib")

from fbwhq import plots  # noqa: E402
from fbwhq.design import design  # noqa: E402
from fbwhq.loops.margins import loop_margins  # noqa: E402
from fbwhq.model import load_model  # noqa: E402
from fbwhq.report import build_report  # noqa: E402
from fbwhq.report import campaign  # noqa: E402
from fbwhq.synthesis.contract import loop_at_inputs  # noqa: E402


@pytest.fixture(scope="module")
def res_1a():
    from fbwhq.seed.cases import cg_partner

    m = load_model("1a")
    return design(m, target="level1", robust=True, cg_partner=cg_partner(m))   # as the report designs it


def test_the_design_and_its_json_give_the_design_loop(res_1a):
    d = json.loads(json.dumps(res_1a.to_dict()))
    a, b = plots.broken_loop_of(res_1a), plots.broken_loop_of(d)
    assert a.to_dict() == b.to_dict() == res_1a.loop.to_dict()
    assert len(a.states) > len(res_1a.model.states)      # the actuators are in the loop


def test_the_marked_margins_are_the_reported_ones(res_1a):
    """The figure marks loop_margins of broken_loop_of(...): on the design's loop they are the JSON's numbers;
    on the bare airframe + gains loop (the figure's loop before) the phase margin differs (1a: 113.1 vs 112.5 deg)."""
    d = json.loads(json.dumps(res_1a.to_dict()))
    loop = plots.broken_loop_of(d)
    bare = loop_at_inputs(res_1a.model, res_1a.synthesis.controller)
    moved = 0
    for j, name in enumerate(loop.inputs):
        rep = d["margins"]["loops"][name]
        mg = loop_margins(loop, j)
        for key, got in (("phase_margin_deg", mg.phase_margin_deg), ("delay_margin_s", mg.delay_margin)):
            want = rep[key]
            if want is None or not math.isfinite(got):
                assert want is None or not math.isfinite(float(want)), (name, key, got, want)
                continue
            assert got == pytest.approx(want, rel=1e-9), (name, key)
        pm_bare = loop_margins(bare, j).phase_margin_deg
        moved += math.isfinite(pm_bare) and math.isfinite(mg.phase_margin_deg) and abs(pm_bare - mg.phase_margin_deg) > 1e-3
    assert moved, "the bare loop's margins should differ somewhere (else this test could not fail)"


def test_a_json_without_a_loop_is_refused():
    from fbwhq.errors import FbwhqError

    with pytest.raises(FbwhqError, match="no loop_at_inputs"):
        plots.broken_loop_of({"case": "x"})


def test_a_cached_design_draws_the_loop_figure(tmp_path):
    with campaign.use_cache(tmp_path / "cache"):
        cold = build_report(["2e"], tmp_path / "cold", design=True, quiet=True, workers=1)
        warm = build_report(["2e"], tmp_path / "warm", design=True, quiet=True, workers=1)   # design from the cache
    for folder in (cold, warm):
        assert (folder / "2e-design-loops.png").is_file() and (folder / "2e-design-loops.svg").is_file()
        assert "2e-design-loops.png" in (folder / "2e.html").read_text(encoding="utf-8")
    assert (cold / "2e-design-loops.png").read_bytes() == (warm / "2e-design-loops.png").read_bytes()
