"""`report` on flights whose mission acted on the vehicle: the disturbance table, its JSON and
disturbances.png; `report --compare` over several flights of one mission. Synthetic logs written
by the flight-log writer (tests/disturbance_logs.py), so the expected numbers are known."""

from __future__ import annotations

import json
import math

import pytest
from disturbance_logs import EVENTS_S, write_flight

from asmc_offboard.cli import main


def test_that_a_flight_with_accepted_actions_gets_one_disturbance_row_per_event(tmp_path,
                                                                              capsys):
    log = write_flight(tmp_path / "asmc", peak_m=0.2, tau_s=0.5, floor_m=0.01)
    assert main(["report", str(log), "--out", str(tmp_path / "rep")]) == 0
    text = capsys.readouterr().out
    assert "disturbances: 2 accepted mission actions" in text
    assert "SIH_MASS=1.3" in text and "SIH_MASS=1.0" in text and "SIH_KDV" not in text
    doc = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    first, second = doc["disturbances"]
    assert first["event"]["t_s"] == pytest.approx(EVENTS_S[0])   # the ack, not the send
    assert second["event"]["t_s"] == pytest.approx(EVENTS_S[1])  # no ack: its sent_s
    assert first["peak_m"] == pytest.approx(0.2, abs=1e-6)
    # band = max(0.05, 2 × 0.01); 0.01 + 0.19 exp(−t/0.5) = 0.05 at t = 0.5 ln(0.19/0.04)
    assert first["band_m"] == pytest.approx(0.05)
    assert first["recovery_s"] == pytest.approx(0.5 * math.log(0.19 / 0.04), abs=0.021)
    # the restore comes 9.96 s later: the window stops at the row before it; the hold ends 35 s (its last row 34.98 s)
    assert first["window_end"] == "next_event" and first["window_s"][1] == pytest.approx(24.98)
    assert second["window_end"] == "segment_end" and second["window_s"][1] == pytest.approx(34.98)
    assert first["gamma_hat_before"][2] == pytest.approx(0.5)
    assert first["gamma_hat_after"][2] == pytest.approx(2.0)
    assert first["thrust"]["signal"] == "thrust_norm"
    assert first["motors"]["signal"] == "motor_out_mean"
    png = tmp_path / "rep" / "disturbances.png"
    assert png.stat().st_size > 20_000
    # the existing figures and metrics are still there
    assert (tmp_path / "rep" / "controls.png").exists() and "controllers" in doc


def test_that_a_flight_without_actions_reports_as_before(tmp_path, capsys):
    log = write_flight(tmp_path / "plain", actions=[])
    assert main(["report", str(log), "--out", str(tmp_path / "rep"), "--no-plots"]) == 0
    assert "disturbances" not in capsys.readouterr().out
    doc = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert "disturbances" not in doc and not (tmp_path / "rep" / "disturbances.png").exists()


def test_that_the_autopilots_own_controller_is_measured_on_its_motors(tmp_path, capsys):
    log = write_flight(tmp_path / "ap", controller="autopilot", chatter=0.05)
    assert main(["report", str(log), "--out", str(tmp_path / "rep"), "--json",
                 "--no-plots"]) == 0
    doc = json.loads(capsys.readouterr().out)
    first = doc["disturbances"][0]
    assert first["thrust"]["signal"] == "motor_out_mean"
    assert first["thrust"]["hf_fraction"] > 0.9          # the 12 Hz wobble dominates
    assert first["gamma_hat_after"] == [None, None, None] or all(
        math.isnan(v) for v in first["gamma_hat_after"])


def test_that_compare_overlays_flights_labelled_by_controller(tmp_path, capsys):
    a = write_flight(tmp_path / "a", controller="asmc", peak_m=0.2, tau_s=0.5)
    p = write_flight(tmp_path / "p", controller="pid", peak_m=0.4, tau_s=1.5)
    b = write_flight(tmp_path / "b", controller="benchmark", peak_m=0.25, chatter=0.05)
    out = tmp_path / "cmp"
    assert main(["report", "--compare", str(a), str(p), str(b), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "3 flights of 'payload_step_px4': asmc (finished), pid (finished), benchmark" in text
    rows = [ln for ln in text.splitlines() if ln.startswith("#0 SIH_MASS=1.3")]
    assert [r.split()[2] for r in rows] == ["asmc", "pid", "benchmark"]
    assert [float(r.split()[3]) for r in rows] == pytest.approx([0.2, 0.4, 0.25], abs=1e-3)
    doc = json.loads((out / "compare.json").read_text())
    assert set(doc["flights"]) == {"asmc", "pid", "benchmark"}
    assert doc["flights"]["pid"]["disturbances"][0]["peak_m"] == pytest.approx(0.4, abs=1e-6)
    assert (out / "compare.png").stat().st_size > 20_000


def test_that_compare_labels_two_flights_of_one_controller_by_folder(tmp_path, capsys):
    a = write_flight(tmp_path / "run-1")
    b = write_flight(tmp_path / "run-2")
    assert main(["report", str(a), "--compare", str(b), "--out", str(tmp_path / "c"),
                 "--no-plots", "--json"]) == 0
    assert set(json.loads(capsys.readouterr().out)["flights"]) == {"asmc", "asmc (run-2)"}


def test_that_compare_needs_two_flights_and_report_needs_a_log(tmp_path, capsys):
    a = write_flight(tmp_path / "a")
    assert main(["report", "--compare", str(a), "--out", str(tmp_path / "c")]) == 2
    assert "at least two flights" in capsys.readouterr().err
    assert main(["report"]) == 2
    assert "give a LOG folder" in capsys.readouterr().err
