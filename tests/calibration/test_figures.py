"""Every calibration figure function returns a drawable matplotlib Figure."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from hydrolab.calibration.designs import ccd, scale_into_envelope, standard_loadings
from hydrolab.calibration.dynamic import dynamic_test
from hydrolab.calibration.evaluation import EvaluationSettings, evaluate_methods
from hydrolab.calibration.recalibrate import recalibrate
from hydrolab.calibration.sensor import drifted, synthetic_omega160
from hydrolab.calibration.validity import (
    applied_vs_measured,
    noise_control,
    raw_record,
    repetition_test,
)
from hydrolab.figures import calibration as figs


@pytest.fixture(scope="module")
def stuff():
    base = synthetic_omega160(seed=0)
    true = drifted(base, 3, seed=1)
    res = recalibrate(base.matrix, true.session(standard_loadings(4, base.ranges), seed=2),
                      "ccd", ranges=base.ranges)
    return base, true, res


def _draw(fig):
    assert isinstance(fig, Figure)
    fig.canvas.draw()  # Agg canvas of a bare Figure: renders without pyplot


def test_all_figures(stuff):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    base, true, res = stuff
    d = scale_into_envelope(ccd(6, seed=0), base.ranges)
    rec = raw_record(true, lambda t: np.outer(np.minimum(t, 1), [0, 0, 500, 0, 0, 0]),
                     duration=1.0, seed=3)
    dyn = [dynamic_test(true, {"prior": base.matrix, "new": res.matrix}, kind=k, duration=1.0,
                        seed=4) for k in ("step", "sine")]
    ev = evaluate_methods(EvaluationSettings(n_sensors=1, max_online=2, max_traditional=8,
                                             n_validation=10), seed=0)
    avm = {"prior": applied_vs_measured(true, base.matrix, d.physical[:10], seed=5),
           "new": applied_vs_measured(true, res.matrix, d.physical[:10], seed=5)}
    made = [
        figs.fig20_loading_graph(base.ranges, d.physical),
        figs.fig26_raw_outputs(rec),
        figs.fig27_noise_control(rec, noise_control(rec.voltages, 1000.0)),
        figs.fig29_sensitivity(res),
        figs.fig30_after_calibration(avm),
        figs.fig32_dynamic_output(dyn),
        figs.fig33_dynamic_inputs(dyn),
        figs.fig34_dynamic_error(dyn[1]),
        figs.fig35_repetition({"new": repetition_test(true, res.matrix, seed=6)}),
        figs.fig_accuracy_vs_loadings(ev),
        figs.fig_matrices(res.prior_matrix, res.matrix),
    ]
    for f in made:
        FigureCanvasAgg(f)
        _draw(f)


def test_table9_figure_plots_the_needed_loadings():
    st = EvaluationSettings(n_sensors=2, max_online=4, max_traditional=8, n_validation=15)
    ev = evaluate_methods(st, seed=1, methods=("ridge", "axes"))
    fig = figs.fig_table9_loadings(ev, thesis={"ridge": (2, 6), "axes": (12, 20)})
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    for line, m in zip(ax.lines, ("ridge", "axes"), strict=True):
        np.testing.assert_array_equal(np.sort(line.get_xdata()), np.sort(ev.needed(m)))
    assert [t.get_text() for t in ax.get_yticklabels()] == ["ridge", "axes"]
