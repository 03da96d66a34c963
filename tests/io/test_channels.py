"""A non-default rig's own data through a channel map: another DAQ layout (names, units,
delimiter, gauge pressures, no tank column) read back to the SI log, and replayed on the
simulator with that rig's mass, areas and supply pressure."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.cli import main
from hydrolab.errors import DataError
from hydrolab.io.channels import read_channel_map, read_mapped
from hydrolab.io.logs import read_log
from hydrolab.plant.params import ServoParams
from hydrolab.plant.replay import replay
from hydrolab.plant.testbed import VirtualTestBed

ATM = 1.01325e5
MAP = """hydrolab-channels = 1
[file]
delimiter = ";"
comment = "%"
skip_rows = 1
[meta]
mass_kg = 320.0
supply_pressure_pa = 16e6
tank_pressure_pa = 2e5
source = "rig B (test): ControlDesk-style export"
[columns]
t  = { column = "time", unit = "ms" }
u  = { column = "AO1_valve", unit = "V" }
us = { column = "AI3_lvdt", unit = "mV" }
xp = { column = "pos", unit = "mm" }
p1 = { column = "pA", unit = "bar", offset = 1.01325 }
p2 = { column = "pB", unit = "bar", offset = 1.01325 }
ps = { column = "pP", unit = "bar", offset = 1.01325 }
pt = { value = 2e5 }
"""


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    """A rig unlike Tables 1-2 (320 kg, larger cylinder, 16 MPa) logged by its own DAQ."""
    d = tmp_path_factory.mktemp("rigB")
    truth = ServoParams().replace(m=320.0, A1=1.2e-3, A2=6.5e-4, ps=16e6, pt=2e5)
    t = np.arange(800) * 1e-3
    u = np.where((t > 0.1) & (t < 0.4), 2.0, np.where(t >= 0.4, -2.0, 0.0))
    log = VirtualTestBed(truth, seed=5).run(u, name="rigB-square")
    export = d / "export.csv"
    lines = ["ControlDesk export, rig B", "time;AO1_valve;AI3_lvdt;pos;pA;pB;pP;temp",
             "% units: ms;V;mV;mm;bar(g);bar(g);bar(g);degC"]
    for i in range(log.n):
        lines.append(";".join(f"{v:.9g}" for v in (
            log.t[i] * 1e3, log.u[i], log.us[i] * 1e3, log.xp[i] * 1e3,
            log.p1[i] / 1e5 - 1.01325, log.p2[i] / 1e5 - 1.01325,
            log.ps[i] / 1e5 - 1.01325, 41.5)))
    export.write_text("\n".join(lines) + "\n")
    (d / "rigB.toml").write_text(MAP)
    truth_file = d / "rigB_params.toml"
    ServoParams().replace(m=320.0, A1=1.2e-3, A2=6.5e-4, ps=16e6, pt=2e5).save(truth_file)
    return d, log, truth


def test_mapped_export_is_the_si_log(rig):
    d, log, _ = rig
    got = read_mapped(d / "export.csv", d / "rigB.toml")
    assert got.mass == 320.0 and got.supply_pressure == 16e6 and got.tank_pressure == 2e5
    assert got.meta["channel_map"] == "rigB.toml" and float(got.meta["sample_rate_hz"]) == \
        pytest.approx(1000.0)
    for c in ("t", "u", "us", "xp", "p1", "p2", "ps"):
        # 9 significant digits in the export: relative 1e-8 of each channel's scale
        np.testing.assert_allclose(got[c], log[c], rtol=0, atol=1e-8 * np.abs(log[c]).max()
                                   + 1e-12, err_msg=c)
    np.testing.assert_array_equal(got["pt"], 2e5)
    assert "temp" not in got.data          # unmapped columns are not carried


def test_replay_with_the_rigs_parameters(rig):
    d, log, truth = rig
    got = read_mapped(d / "export.csv", d / "rigB.toml")
    own = replay(got, ServoParams.load(d / "rigB_params.toml"))
    direct = replay(log, truth)                # the SI log itself, with the true parameters
    default = replay(got, ServoParams())       # Table 1 mass and areas: the wrong cylinder
    for c in ("xp", "p1", "p2", "us"):         # the mapping changes nothing the replay sees
        assert own.rms[c] == pytest.approx(direct.rms[c], rel=1e-3), c
    # the open-loop replay drifts from the noisy first-row state (~0.25 mm RMS over 0.8 s);
    # the wrong cylinder is far worse
    assert default.rms["xp"] > 5 * own.rms["xp"]


def test_cli_convert_then_validate(rig, tmp_path, capsys):
    d, _, _ = rig
    out = tmp_path / "rigB_log.csv"
    assert main(["convert", str(d / "export.csv"), "--map", str(d / "rigB.toml"),
                 "--out", str(out)]) == 0
    assert read_log(out).mass == 320.0
    assert main(["validate", str(out), "--params", str(d / "rigB_params.toml")]) == 0
    assert "320 kg, ps 16 MPa" in capsys.readouterr().out


@pytest.mark.parametrize("edit, message", [
    (("unit = \"bar\", offset", "unit = \"atm\", offset"), "unknown unit 'atm'"),
    (("hydrolab-channels = 1", "hydrolab-channels = 2"), "hydrolab-channels = 1"),
    (("pos", "position"), "column 'position' (mapped to xp"),
    (("{ value = 2e5 }", "{ value = 2e5, column = \"pT\" }"),
     "either column or value"),
])
def test_bad_maps_name_the_problem(rig, tmp_path, edit, message):
    d, _, _ = rig
    bad = tmp_path / "bad.toml"
    bad.write_text(MAP.replace(*edit, 1))
    with pytest.raises(DataError, match=message.replace("(", r"\(")):
        read_mapped(d / "export.csv", read_channel_map(bad))
    out = tmp_path / "never.csv"
    assert main(["convert", str(d / "export.csv"), "--map", str(bad), "--out", str(out)]) == 2
    assert not out.exists()


def test_bad_cell_names_file_and_line(rig, tmp_path):
    d, _, _ = rig
    lines = (d / "export.csv").read_text().splitlines()
    lines[5] = lines[5].replace(";", ";x", 1)
    bad = tmp_path / "export.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"export.csv, line 6: column 'AO1_valve': not a number"):
        read_mapped(bad, d / "rigB.toml")
