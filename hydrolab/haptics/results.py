"""Metrics and the result object of a teleoperation run (docs/model.md §12.3–12.4).

The metrics are those of the thesis's claim "asymptotically exact tracking of position and
contact force" (docs/model.md §1, §12.3), measured rather than assumed:

* position tracking: ``e_x = x_ref − x_p`` (slave loop) and the end-to-end mapping error
  ``e_map = x_0 + K_x (x_m − x_m0) − x_p`` (includes the delay, deadband and rate limit);
* force tracking: ``e_F = F_dev/K_f − F``, the force the hand feels scaled back to the slave side
  minus the true contact force (N; includes the delay, the virtual damping, clipping and the
  thermal limit), ``e_R = F_refl/K_f − F`` (the reflected force before the master side) and the
  sensor's own error ``F_sensor − F``;
* steady-state errors in contact: the means of ``e_x``, ``e_map`` and ``e_F`` over a window at
  the end of a contact hold, and ``e_F`` relative to the contact force;
* valve saturation (share of ticks with ``|v| ≥ u_max``), the device's clipping and thermal
  limit, sensor overload, and the passivity observer's minimum energy and first active time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from hydrolab._json import jsonable
from hydrolab._version import __version__
from hydrolab.errors import DataError
from hydrolab.io.atomic import write_text_atomic
from hydrolab.io.logs import ExperimentLog, read_log, write_log

__all__ = ["TeleopResult", "compute_metrics", "SOURCE"]

SOURCE = "synthetic (hydrolab teleop)"
#: metrics that depend on the wall clock, not on the seed
WALL_CLOCK_KEYS = ("speed_x_realtime", "timing")


def _rms(a) -> float:
    a = np.asarray(a, float)
    return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")


def compute_metrics(cols: dict, *, Kx: float, Kf: float, x0: float, xm0: float, u_max: float,
                    force_clip: float, v_range: float, lsb: float, tol: float,
                    steady=None, dt: float = 1e-3) -> dict:
    """The metrics of a run from its columns (see the module docstring).

    Parameters
    ----------
    cols : dict of arrays
        Columns of :data:`hydrolab.haptics.teleop.COLUMNS`.
    Kx, Kf, x0, xm0 : float
        Position and force scales, slave start and stylus origin.
    u_max, force_clip, v_range, lsb : float
        Valve saturation (V), force clip (N), gauge range and quantum (V).
    tol : float
        Passivity tolerance (J).
    steady : (t0, t1) or None
        Steady-state window (s); None: no steady-state metrics.
    """
    t = cols["t"]
    ex = cols["xref"] - cols["xp_true"]
    emap = x0 + Kx * (cols["xm"] - xm0) - cols["xp_true"]
    F = cols["F"]
    eF = (cols["Fdev"] / Kf - F) if Kf > 0 else np.zeros_like(F)
    eR = (cols["Frefl"] / Kf - F) if Kf > 0 else np.zeros_like(F)
    es = cols["Fsensor"] - F
    contact = F < 0
    E = cols["E"]
    active = E < -tol
    g = np.column_stack([cols[f"g{j}"] for j in range(6)])
    m = {
        "duration_s": float(t[-1] - t[0] + dt) if t.size else 0.0,
        "position_error_rms_m": _rms(ex),
        "position_error_max_m": float(np.max(np.abs(ex))),
        "mapping_error_rms_m": _rms(emap),
        "mapping_error_max_m": float(np.max(np.abs(emap))),
        "force_error_rms_n": _rms(eF),
        "force_error_max_n": float(np.max(np.abs(eF))),
        "force_error_contact_rms_n": _rms(eF[contact]) if contact.any() else 0.0,
        "reflection_error_rms_n": _rms(eR),
        "sensor_error_rms_n": _rms(es),
        "contact_share": float(np.mean(contact)),
        "peak_contact_force_n": float(-F.min()) if F.size else 0.0,
        "peak_reflected_force_n": float(np.max(np.abs(cols["Fdev"]))),
        "valve_saturation_share": float(np.mean(np.abs(cols["v"]) >= u_max)),
        "valve_command_max_v": float(np.max(np.abs(cols["v"]))),
        "force_clip_share": float(np.mean(np.abs(cols["Fm"]) >= force_clip * (1 - 1e-12))),
        "thermal_limit_share": float(np.mean(cols["limited"] != 0)),
        "sensor_overload_share": float(np.mean(np.any(np.abs(g) >= v_range - lsb, axis=1))),
        "passivity_energy_min_j": float(E.min()),
        "passivity_energy_final_j": float(E[-1]),
        "passive": bool(not active.any()),
        "first_active_time_s": float(t[np.argmax(active)]) if active.any() else None,
        "stable": bool(np.all(np.isfinite(cols["xp_true"]))
                       and float(np.max(np.abs(cols["xm"] - xm0))) < 0.5),
    }
    if steady is not None:
        w = (t >= steady[0]) & (t < steady[1])
        if w.any():
            Fw = float(np.mean(F[w]))
            m.update({
                "steady_window_s": [float(steady[0]), float(steady[1])],
                "steady_in_contact": bool(np.all(contact[w])),
                "steady_contact_force_n": Fw,
                "steady_position_error_m": float(np.mean(ex[w])),
                "steady_mapping_error_m": float(np.mean(emap[w])),
                "steady_force_error_n": float(np.mean(eF[w])),
                "steady_force_error_rel": float(np.mean(eF[w]) / Fw) if Fw != 0 else 0.0,
                "steady_reflected_force_n": float(np.mean(cols["Fdev"][w])),
            })
    return m


@dataclass(frozen=True, eq=False)
class TeleopResult:
    """One teleoperation run: the recorded columns (SI), the metrics and the provenance.

    :meth:`save` writes it as a CSV experiment log, :meth:`load` reads that back.

    Attributes
    ----------
    columns : dict of numpy.ndarray
        :data:`hydrolab.haptics.teleop.COLUMNS` plus the rig's measured ``us``, ``p1``, ``p2``,
        ``ps``, ``pt``.
    metrics : dict
        :func:`compute_metrics`, plus ``timing`` in real-time mode.
    meta : dict
        Scenario, settings, environment, sensor, seed, version; ``switch`` (settings, rounds,
        counts, events) for a run under the intelligent switch.
    events : tuple of SwitchEvent
        Every decision of the intelligent switch (empty without it).
    success : bool
        False if the run diverged (the columns are NaN from the failure on).
    message : str
    supervisor : SwitchSupervisor or None
        The intelligent switch's supervisor of a run under it (requests and proposals of every
        round; not saved), else None.
    """

    columns: dict
    metrics: dict
    meta: dict
    success: bool = True
    message: str = "ok"
    supervisor: object = field(default=None, repr=False)

    def __getitem__(self, name):
        return self.columns[name]

    @property
    def t(self) -> np.ndarray:
        return self.columns["t"]

    @property
    def events(self) -> tuple:
        """The switch's :class:`~hydrolab.control.switch.SwitchEvent` log (empty without it)."""
        from hydrolab.control.switch import SwitchEvent

        sw = self.meta.get("switch")
        return tuple(SwitchEvent.from_dict(d) for d in sw["events"]) if sw else ()

    def count(self, kind: str) -> int:
        """Number of switch events of ``kind`` (``"switch"``, ``"revert"``, ...)."""
        return sum(1 for e in self.events if e.kind == kind)

    @staticmethod
    def events_from_log(log) -> list:
        """The switch events from a written run's metadata (``switch_events``)."""
        from hydrolab.control.switch import SwitchEvent

        return [SwitchEvent.from_dict(d) for d in json.loads(log.meta.get("switch_events",
                                                                          "[]"))]

    def summary(self) -> str:
        """The metrics as text."""
        m = self.metrics
        lines = [
            f"teleoperation run '{self.meta.get('scenario', '?')}': {m['duration_s']:.3g} s, "
            f"environment {self.meta.get('environment', '?')}, sensor calibration "
            f"{self.meta.get('calibration', '?')}",
            f"  position tracking  RMS {m['position_error_rms_m'] * 1e3:.3f} mm, max "
            f"{m['position_error_max_m'] * 1e3:.3f} mm (xref − xp); mapping RMS "
            f"{m['mapping_error_rms_m'] * 1e3:.3f} mm",
            f"  force tracking     RMS {m['force_error_rms_n']:.2f} N, max "
            f"{m['force_error_max_n']:.2f} N (Fdev/Kf − F); reflection RMS "
            f"{m['reflection_error_rms_n']:.2f} N; sensor RMS "
            f"{m['sensor_error_rms_n']:.2f} N",
            f"  contact            {100 * m['contact_share']:.1f} % of the time, peak "
            f"{m['peak_contact_force_n']:.1f} N; peak force on the hand "
            f"{m['peak_reflected_force_n']:.3f} N",
        ]
        if "steady_force_error_n" in m:
            lines.append(
                f"  steady state       F {m['steady_contact_force_n']:.1f} N, position error "
                f"{m['steady_position_error_m'] * 1e6:.2f} µm, mapping "
                f"{m['steady_mapping_error_m'] * 1e6:.1f} µm, force error "
                f"{m['steady_force_error_n']:.2f} N ({100 * m['steady_force_error_rel']:.2f} %)")
        fat = m["first_active_time_s"]
        lines += [
            f"  valve              saturated {100 * m['valve_saturation_share']:.1f} % of the "
            f"time, max |v| {m['valve_command_max_v']:.2f} V",
            f"  device             force clipped {100 * m['force_clip_share']:.1f} %, thermal "
            f"limit {100 * m['thermal_limit_share']:.1f} %; sensor overload "
            f"{100 * m['sensor_overload_share']:.1f} %",
            f"  passivity observer min E {m['passivity_energy_min_j'] * 1e3:.3f} mJ, final "
            f"{m['passivity_energy_final_j'] * 1e3:.3f} mJ: "
            + ("passive" if m["passive"] else f"ENERGY INJECTED from t = {fat:.3f} s"),
            f"  stable             {'yes' if m['stable'] else 'NO'}",
        ]
        sw = self.meta.get("switch")
        if sw:
            c = sw["counts"]
            lines.append(
                f"  switch             {sw['rounds']} search rounds: {c['switch']} hand-overs, "
                f"{c['revert']} reverts, {c['commit']} commits, {c['reject']} refused, "
                f"{c['stale']} stale"
                + ("" if "final_gains" not in sw else "; final gains "
                   + ", ".join(f"{g:.4g}" for g in sw["final_gains"])))
        tm = m.get("timing")
        if tm:
            lines.append(
                f"  real time          {tm['ticks']} ticks at {tm['rate_hz']:.0f} Hz: jitter p50 "
                f"{tm['jitter_p50_us']:.1f} µs, p99 {tm['jitter_p99_us']:.1f} µs, max "
                f"{tm['jitter_max_us']:.1f} µs; deadline misses {tm['deadline_misses']}; "
                f"compute p99 {tm['compute_p99_us']:.1f} µs; scheduler {tm['scheduler']}")
        elif "speed_x_realtime" in m:
            lines.append(f"  lock-step          {m['speed_x_realtime']:.0f}× real time")
        return "\n".join(lines)

    def to_log(self) -> ExperimentLog:
        """The run as an :class:`~hydrolab.io.logs.ExperimentLog` (data contract, DESIGN.md):
        the rig's channels (``u``, ``us``, ``xp``, ``p1``, ``p2``, ``ps``, ``pt``, measured),
        ``xref``, ``F`` (true contact force), ``vp`` and the teleoperation columns ``xm``,
        ``Fsensor``, ``Fm`` … as extra columns; metadata with the settings and the metrics."""
        c = self.columns
        p = self.meta["params"]
        meta = {"hydrolab-log": 1, "mass_kg": p["m"], "supply_pressure_pa": p["ps"],
                "tank_pressure_pa": p["pt"], "sample_rate_hz": 1.0 / self.meta["dt"],
                "source": SOURCE, "hydrolab_version": __version__}
        for key in ("scenario", "environment", "calibration", "seed"):
            meta[key] = json.dumps(self.meta.get(key))
        meta["teleop_settings"] = json.dumps(self.meta["settings"])
        meta["environment_model"] = json.dumps(self.meta.get("environment_model"))
        meta["operator"] = json.dumps(self.meta.get("operator"))
        # wall-clock figures vary run to run: kept out of the file (same seed, same bytes)
        meta["metrics"] = json.dumps(jsonable({k: v for k, v in self.metrics.items()
                                                if k not in WALL_CLOCK_KEYS}))
        meta["units"] = "SI: s, m, m/s, V, Pa, N, J"
        order = ["t", "u", "us", "xp", "p1", "p2", "ps", "pt", "xref", "F", "vp", "xm", "xh",
                 "Fsensor", "Frefl", "Fm", "Fdev", "xp_true", "xm_true", "vm", "E", "v",
                 "q_thermal", "limited", "g0", "g1", "g2", "g3", "g4", "g5"]
        sw = self.meta.get("switch")
        if sw:
            meta["switch_settings"] = json.dumps(jsonable(sw["settings"]))
            meta["switch_baseline"] = json.dumps(sw["baseline"])
            meta["switch_rounds"] = sw["rounds"]
            meta["switch_counts"] = json.dumps(sw["counts"])
            meta["switch_event_codes"] = json.dumps(sw["event_codes"])
            meta["switch_events"] = json.dumps(jsonable(sw["events"]))
            order += sorted(k for k in c if k.startswith("g_")) + ["event"]
        return ExperimentLog.from_arrays(meta=meta, **{k: c[k] for k in order})

    def save(self, path) -> None:
        """Write the run as a CSV experiment log (atomically): :meth:`to_log`."""
        write_log(self.to_log(), path)

    def save_csv(self, path) -> None:
        """The same as :meth:`save` (the name the CLI and older scripts use)."""
        self.save(path)

    @classmethod
    def load(cls, path) -> TeleopResult:
        """Read a run written by :meth:`save`.

        The result holds every column of the file, the metrics without the wall-clock ones
        (``speed_x_realtime``, ``timing``: the file does not keep them) and the provenance the
        file records (scenario, environment, calibration, seed, settings, operator, the
        parameters ``m``, ``ps``, ``pt``, the switch's settings, rounds, counts and events);
        ``supervisor`` is None. Saving it again writes the same bytes.

        Raises
        ------
        DataError
            If the file is not a valid log or not a hydrolab teleoperation run; the message
            names the file and the metadata key.
        """
        log = read_log(path)
        m = log.meta
        if m.get("source") != SOURCE:
            raise DataError(f"not a hydrolab teleoperation run: source is {m.get('source')!r}, "
                            f"expected {SOURCE!r} (a file written by TeleopResult.save)",
                            path=path)

        def field_of(key):
            try:
                return json.loads(m[key])
            except KeyError:
                raise DataError(f"metadata {key!r} missing; expected a file written by "
                                "TeleopResult.save", path=path) from None
            except json.JSONDecodeError as exc:
                raise DataError(f"metadata {key!r} is not valid JSON ({exc.msg})",
                                path=path) from None

        meta = {key: field_of(key) for key in ("scenario", "environment", "calibration",
                                                "seed", "environment_model", "operator")}
        meta["settings"] = field_of("teleop_settings")
        meta["params"] = {"m": log.mass, "ps": log.supply_pressure, "pt": log.tank_pressure}
        meta["dt"] = meta["settings"]["dt"]
        if "switch_events" in m:
            meta["switch"] = {"settings": field_of("switch_settings"),
                              "baseline": field_of("switch_baseline"),
                              "rounds": int(log.meta_float("switch_rounds")),
                              "counts": field_of("switch_counts"),
                              "event_codes": field_of("switch_event_codes"),
                              "events": field_of("switch_events")}
        metrics = field_of("metrics")
        # a failed run's metrics are {duration_s, stable, message} (a diverged run has NaN
        # columns, which a log cannot hold, so a file normally holds a successful run)
        return cls(dict(log.data), metrics, meta, success="message" not in metrics,
                   message=metrics.get("message", "ok"))

    def metrics_json(self) -> str:
        return json.dumps({"metrics": jsonable(self.metrics), "meta": jsonable(
            {k: v for k, v in self.meta.items()})}, indent=2, sort_keys=True)

    def save_json(self, path) -> None:
        """Write metrics and provenance as JSON (atomically)."""
        write_text_atomic(path, self.metrics_json() + "\n")
