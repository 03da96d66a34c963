"""The thesis's computable figures and tables (docs/model.md §13): their numbers, titles and the
notebook that produces each. The report's contents page lists exactly these, in this order, and
names the ones no notebook produced."""

from __future__ import annotations

import re

from hydrolab.errors import ParameterError

__all__ = ["ITEMS", "VERDICTS", "anchor", "normalize_id", "owner", "required_ids", "title"]

#: (id, thesis title, notebook stem that produces it)
ITEMS: tuple[tuple[str, str, str], ...] = (
    ("Fig. 2", "Verification of identified model's stability (3 cases)", "01_plant_model"),
    ("Fig. 9", "Random search behaviour of PSO", "03_controller"),
    ("Fig. 10", "Random search behaviour of PSO in the space of answers", "03_controller"),
    ("Fig. 11", "Optimization convergence", "03_controller"),
    ("Fig. 12", "Valve output during step input", "03_controller"),
    ("Fig. 13", "Slider response to a sine input", "03_controller"),
    ("Fig. 14", "Valve output during the sine input", "03_controller"),
    ("Fig. 20", "Sample complex loading graph", "05_calibration"),
    ("Fig. 26", "Raw outputs", "05_calibration"),
    ("Fig. 27", "Output after noise control", "05_calibration"),
    ("Fig. 28", "SI calibration complex loading graph of OMEGA160", "05_calibration"),
    ("Fig. 29", "Sensitivity of the matrix elements", "05_calibration"),
    ("Fig. 30", "Force sensor after calibration", "05_calibration"),
    ("Fig. 32", "Sensor output, dynamic test with step and sine", "05_calibration"),
    ("Fig. 33", "Applied step and sine inputs", "05_calibration"),
    ("Fig. 34", "Error in dynamic test for sine inputs", "05_calibration"),
    ("Fig. 35", "Error when applying Fz", "05_calibration"),
    ("Fig. 36", "Error when applying Tz", "05_calibration"),
    ("Fig. 37", "Response to sine with pressure disturbance", "04_stability"),
    ("Fig. 38", "Inputs/outputs when the error is minimal", "04_stability"),
    ("Fig. 39", "Ramp response with mass disturbance", "04_stability"),
    ("Fig. 41", "Cartesian device space of PHANTOM 1.5 6DOF", "06_haptics"),
    ("Fig. 42", "Base joint space", "06_haptics"),
    ("Fig. 43", "Interaction of teleoperation", "06_haptics"),
    ("Fig. 44", "(a) position (b) XY position-force, simple contact, forward and backward",
     "06_haptics"),
    ("Fig. 45", "(a) slider position (b) position-force, simple contact", "06_haptics"),
    ("Table 1", "System specifications", "01_plant_model"),
    ("Table 2", "MCMC model parameters", "02_identification"),
    ("Table 3", "Control parameters based on optimisation convergence", "03_controller"),
    ("Table 4", "PHANTOM Premium specifications", "06_haptics"),
    ("Table 5", "Main specifications of OMEGA160-IP60", "05_calibration"),
    ("Table 6", "Sensing range and resolution of OMEGA160", "05_calibration"),
    ("Table 7", "First calibration matrix", "05_calibration"),
    ("Table 8", "Final calibration matrix", "05_calibration"),
    ("Table 9", "Number of necessary loadings per calibration cycle", "05_calibration"),
    ("Table 10", "Ball specifications", "06_haptics"),
    ("Table 11", "Proposed vs traditional methods", "05_calibration"),
)

#: the verdicts a claim record may carry
VERDICTS = ("confirmed", "contradicted", "not testable")

_ID = re.compile(r"^\s*(fig|figure|table)\.?\s*(\d+)\s*$", re.IGNORECASE)


def normalize_id(item_id: str) -> str:
    """``"fig 2"``, ``"Figure 2"``, ``"Fig. 2"`` -> ``"Fig. 2"``; ``"table 9"`` -> ``"Table 9"``.

    Raises
    ------
    ParameterError
        If ``item_id`` does not name a figure or table by number.
    """
    m = _ID.match(str(item_id))
    if not m:
        raise ParameterError(f"figure/table id {item_id!r}: expected 'Fig. N' or 'Table N'")
    kind = "Fig." if m.group(1).lower().startswith("fig") else "Table"
    return f"{kind} {int(m.group(2))}"


def anchor(item_id: str) -> str:
    """The HTML anchor of a figure or table: ``"Fig. 2"`` -> ``"fig-2"``."""
    kind, num = normalize_id(item_id).split()
    return f"{'fig' if kind == 'Fig.' else 'table'}-{num}"


def required_ids(notebook: str | None = None) -> list[str]:
    """The ids the report must contain, in thesis order (optionally of one notebook only)."""
    return [i for i, _t, nb in ITEMS if notebook is None or nb == notebook]


def owner(item_id: str) -> str | None:
    """The notebook stem that produces ``item_id`` (None for an item outside the index)."""
    item_id = normalize_id(item_id)
    return next((nb for i, _t, nb in ITEMS if i == item_id), None)


def title(item_id: str) -> str | None:
    """The thesis's title of ``item_id`` (None for an item outside the index)."""
    item_id = normalize_id(item_id)
    return next((t for i, t, _nb in ITEMS if i == item_id), None)
