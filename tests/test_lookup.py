"""The one registry lookup of the base layer (``hydrolab._checks.lookup``) and its users."""

import pytest

from hydrolab._checks import lookup
from hydrolab.control.cosim import get_scenario
from hydrolab.errors import ParameterError
from hydrolab.haptics.contact import get_environment
from hydrolab.haptics.scenarios import get_scenario as get_teleop_scenario
from hydrolab.plant.testbed import get_experiment


def test_lookup_returns_the_item_and_names_what_is_available():
    table = {"a": 1, "b": 2}
    assert lookup("thing", "b", table) == 2
    with pytest.raises(ParameterError, match=r"^unknown thing 'c'; available: a, b$"):
        lookup("thing", "c", table)
    # an unhashable name is a bad name too, not a TypeError from the dict
    with pytest.raises(ParameterError, match=r"unknown thing \['a'\]"):
        lookup("thing", ["a"], table)


@pytest.mark.parametrize(("get", "kind", "known"), [
    (get_scenario, "scenario", "mass-disturbance"),
    (get_teleop_scenario, "scenario", "ball-contact"),
    (get_environment, "environment", "ball"),
    (get_experiment, "experiment", "steps"),
])
def test_every_registry_uses_it(get, kind, known):
    assert get(known) is get(known)
    with pytest.raises(ParameterError, match=f"unknown {kind} 'nope'; available: .*{known}"):
        get("nope")
