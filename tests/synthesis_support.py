"""Synthesis problems the tests share: a bundled case with its Level 1 targets (MIL-F-8785C, margin 0.2), the
default structured loop (``fbwhq.synthesis.structured._Loop``: namer, SQP and structured tests) and a controller
designed by one registry method (robustness and checks tests)."""

from fbwhq import load_model
from fbwhq.criteria import load_spec
from fbwhq.grading import resolve_class_category
from fbwhq.synthesis import structured as st
from fbwhq.synthesis.contract import input_limits
from fbwhq.synthesis.from_spec import open_loop_inputs, targets_from_spec
from fbwhq.synthesis.registry import get_method

CASES = ["1a", "1d", "2a", "2e", "2g"]


def level1_targets(m):
    """``(spec, class, category, targets)`` of model ``m``: Level 1 of MIL-F-8785C, margin 0.2."""
    spec = load_spec("mil-f-8785c")
    cls, cat = resolve_class_category(m, None, None)
    _, oli = open_loop_inputs(m, spec, cls, cat)
    tg, _ = targets_from_spec(spec, cls, cat, 1, margin=0.2, **oli)
    return spec, cls, cat, tg


def structured_problem(case):
    """``(model, targets, loop)`` of ``case``."""
    m = load_model(case)
    tg = level1_targets(m)[3]
    arch = st.default_architecture(m.B, m.states, m.inputs, m.condition.speed)
    return m, tg, st._Loop(m.A, m.B, m.states, m.inputs, arch)


def designed_controller(case, method, **opts):
    """``(model, spec, class, category, limits, controller)``: ``case`` designed by registry ``method``."""
    m = load_model(case)
    spec, cls, cat, tg = level1_targets(m)
    lim = input_limits(m)
    return m, spec, cls, cat, lim, get_method(method)(m, tg, lim, **opts).controller
