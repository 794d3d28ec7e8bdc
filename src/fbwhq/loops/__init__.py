"""Loop analysis at the actuator inputs (layer 4).

Everything here is computed from a loop broken at the actuator inputs (:class:`LoopAtInputs`) or
from a closed-loop system; nothing imports the synthesis, design or schedule layers.

- :mod:`fbwhq.loops.broken`: the loop transfer ``L(s) = C (sI - A)^-1 B + D`` broken at the
  actuator inputs, closed by ``u = -y``, with actuators, washouts, sensors, pure delays (Pade) and
  the zero-order hold of a sampled controller.
- :mod:`fbwhq.loops.margins`: loop-at-a-time gain (both directions), phase and delay margins,
  loop-at-a-time and simultaneous (multi-loop) disk margins.
- :mod:`fbwhq.loops.responses`: time responses to pilot steps and gusts, deflections and rates
  against their limits, step metrics only where a steady state exists.
- :mod:`fbwhq.loops.robustness`: the uncertainty model (aerodynamic stability and control
  derivatives perturbed, kinematic and trim terms held) and the pass fraction with its interval.
- :mod:`fbwhq.loops.gate`: the acceptance-gate checks as data.

Conventions: docs/loops.md and docs/robustness.md.
"""

from .broken import LoopAtInputs, pade_ss
from .gate import (Assessment, Gate, GateCheck, acceptance_gate, bandwidth_check, disk_margin_check,
                   graded_checks, limit_check_list, margin_checks, stability_check)
from .margins import (LoopMargins, MarginReport, disk_margin_siso, frequency_range, loop_margins,
                      margins_at_inputs, multiloop_disk_margin, siso_margins)
from .responses import Response, Scenario, default_scenarios, limit_checks, simulate, simulate_many, step_metrics
from .robustness import (RobustnessResult, UncertaintyModel, Verdict, pass_fraction, uncertainty_from_model,
                         uncertainty_model, wilson_interval)

__all__ = ["LoopAtInputs", "pade_ss",
           "LoopMargins", "MarginReport", "siso_margins", "loop_margins", "margins_at_inputs", "disk_margin_siso",
           "multiloop_disk_margin", "frequency_range",
           "Scenario", "Response", "default_scenarios", "simulate", "simulate_many", "step_metrics", "limit_checks",
           "UncertaintyModel", "uncertainty_model", "uncertainty_from_model", "Verdict", "RobustnessResult",
           "pass_fraction", "wilson_interval",
           "GateCheck", "Gate", "Assessment", "acceptance_gate", "margin_checks", "disk_margin_check",
           "limit_check_list", "bandwidth_check", "stability_check", "graded_checks"]
