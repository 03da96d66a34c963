"""Re-calibration of 6-axis force/torque sensors in place (docs/model.md §9–10; thesis ch. 5–6).

Modules: :mod:`~hydrolab.calibration.sensor` (sensor model, synthetic Omega160),
:mod:`~hydrolab.calibration.envelope` (compound-load rule), :mod:`~hydrolab.calibration.designs`
(CCD and other loading designs), :mod:`~hydrolab.calibration.fits` (traditional fit, response
surfaces, % FS errors), :mod:`~hydrolab.calibration.recalibrate` (online re-calibration, gravity
loadings) with :mod:`~hydrolab.calibration.drift` (drift models, their fit and automatic
choice), :mod:`~hydrolab.calibration.hierarchical` (drift scales inferred from the session),
:mod:`~hydrolab.calibration.ccd_drift` (the Fig. 21 CCD loop over a drift model),
:mod:`~hydrolab.calibration.uncertainty` (predicted 95 % error over the envelope),
:mod:`~hydrolab.calibration.nextload` (the next best loading),
:mod:`~hydrolab.calibration.scenarios` (drift scenarios on real ATI matrices) with
:mod:`~hydrolab.calibration.loadlimits` (the gauges' saturation limit, validation loads),
:mod:`~hydrolab.calibration.element_bound` (the Bayes-optimal element re-calibration in closed
form: its error covariance, failure probability, the element plan and a design search),
:mod:`~hydrolab.calibration.validity` (validity tests of
§6.3), :mod:`~hydrolab.calibration.dynamic` (the slider squeezing a ball, on hydrolab's plant)
and :mod:`~hydrolab.calibration.evaluation` (loadings needed per method, Table 9).
"""

from hydrolab.calibration.designs import (
    CCDSettings,
    Design,
    axes_design,
    ccd,
    random_design,
    scale_into_envelope,
    standard_loadings,
)
from hydrolab.calibration.drift import DRIFT_MODELS, UnderdeterminedError
from hydrolab.calibration.envelope import (
    ATI_COMPOUND_LIMIT,
    CompoundLoadCheck,
    SensorRanges,
    check_compound_load,
    envelope_boundary,
)
from hydrolab.calibration.fits import (
    ErrorReport,
    ResponseSurface,
    TraditionalFit,
    error_report,
    fit_response_surface,
    fit_traditional,
)
from hydrolab.calibration.nextload import next_loading, plan_loadings, standard_fixtures
from hydrolab.calibration.recalibrate import (
    RecalibrationResult,
    RecalibrationSettings,
    gravity_loads,
    gravity_orientations,
    prior_problem,
    recalibrate,
    ridge_update,
)
from hydrolab.calibration.sensor import (
    OMEGA160_RANGES,
    SPEC_UNVERIFIED,
    SensorModel,
    drift_matrix,
    drifted,
    synthetic_omega160,
    tool_transform,
)

__all__ = [
    "DRIFT_MODELS", "UnderdeterminedError", "next_loading", "plan_loadings", "standard_fixtures",
    "prior_problem",
    "ATI_COMPOUND_LIMIT", "CCDSettings", "CompoundLoadCheck", "Design", "ErrorReport",
    "OMEGA160_RANGES", "RecalibrationResult", "RecalibrationSettings", "ResponseSurface",
    "SPEC_UNVERIFIED", "SensorModel", "SensorRanges", "TraditionalFit", "axes_design", "ccd",
    "check_compound_load", "drift_matrix", "drifted", "envelope_boundary", "error_report",
    "fit_response_surface", "fit_traditional", "gravity_loads", "gravity_orientations",
    "random_design", "recalibrate", "ridge_update", "scale_into_envelope", "standard_loadings",
    "synthetic_omega160", "tool_transform",
]
