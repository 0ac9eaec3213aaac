"""A state's start value: FMI 2.0 (section 4.2.4) and FMI 3.0 (the state table of
fmi3Set{VariableType}) allow a set before initialisation of every variable that is
not a constant and has initial = exact or approx, an output or a local too: that is
how a user gives a third-party FMU its initial state (BouncingBall's h,
VanDerPol's x0), as fmpy.simulate_fmu(start_values=...) does. Once initialised,
and for an output the FMU calculates, the set stays refused."""

from __future__ import annotations

import pytest
from fmpy.model_description import ScalarVariable

from windquad_cosim.master.system.checks import set_rule_problem


def variable(causality: str, initial: str | None, variability: str = "continuous") -> ScalarVariable:
    return ScalarVariable("h", 1, type="Real", causality=causality, variability=variability, initial=initial)


@pytest.mark.parametrize("causality, initial", [("output", "exact"), ("output", "approx"), ("local", "exact")])
def test_a_state_with_an_exact_or_approximate_start_may_be_set_before_initialisation(causality, initial):
    assert set_rule_problem("m.h", variable(causality, initial), "instantiated") is None


@pytest.mark.parametrize("mode", ["step"])
def test_a_state_is_still_not_set_in_step_mode(mode):
    assert "FMI allows setting only parameters and inputs" in set_rule_problem("m.h", variable("output", "exact"), mode)


@pytest.mark.parametrize("initial", ["calculated", None])
def test_an_output_the_fmu_calculates_is_refused_before_initialisation_naming_the_rule(initial):
    problem = set_rule_problem("m.h", variable("output", initial), "instantiated")
    assert problem == ("m.h: 'h' is an output the FMU calculates (initial = calculated); before initialisation FMI "
                       "allows setting parameters, inputs and variables with initial = exact or approx")


def test_fmi1_has_no_initial_a_variable_with_a_start_value_may_be_set_before_initialisation():
    # SSP 1.0/2.0 section 5: "either causality = input or a start value for FMI 1.0"
    with_start = ScalarVariable("h", 1, type="Real", causality="output", variability="continuous", start="1")
    internal = ScalarVariable("v", 2, type="Real", causality="internal", variability="continuous", start="0")
    without = ScalarVariable("y", 3, type="Real", causality="output", variability="continuous")
    assert set_rule_problem("m.h", with_start, "instantiated", "1.0") is None
    assert set_rule_problem("m.v", internal, "instantiated", "1.0") is None
    assert set_rule_problem("m.y", without, "instantiated", "1.0") == (
        "m.y: 'y' is an output without a start value; before initialisation FMI 1.0 allows setting parameters, "
        "inputs and variables with a start value")
    assert "FMI allows setting only parameters and inputs" in set_rule_problem("m.h", with_start, "step", "1.0")
