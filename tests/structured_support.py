"""The structured-synthesis problem the namer, SQP and structured tests share: a bundled case, its Level 1
targets (MIL-F-8785C, margin 0.2) and the default structured loop (``fbwhq.synthesis.structured._Loop``)."""

from fbwhq import load_model
from fbwhq.criteria import load_spec
from fbwhq.grading import resolve_class_category
from fbwhq.synthesis import structured as st
from fbwhq.synthesis.from_spec import open_loop_inputs, targets_from_spec

CASES = ["1a", "1d", "2a", "2e", "2g"]


def structured_problem(case):
    """``(model, targets, loop)`` of ``case``."""
    m = load_model(case)
    spec = load_spec("mil-f-8785c")
    cls, cat = resolve_class_category(m, None, None)
    _, oli = open_loop_inputs(m, spec, cls, cat)
    tg, _ = targets_from_spec(spec, cls, cat, 1, margin=0.2, **oli)
    arch = st.default_architecture(m.B, m.states, m.inputs, m.condition.speed)
    return m, tg, st._Loop(m.A, m.B, m.states, m.inputs, arch)
