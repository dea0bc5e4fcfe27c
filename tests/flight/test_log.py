"""Flight log round trip, crash tolerance and the `report` / `check` commands on known data."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from asmc_offboard.cli import main
from asmc_offboard.errors import AsmcError
from asmc_offboard.flight.log import (
    COLUMN_INDEX,
    COLUMNS,
    SEGMENT_KIND_CODES,
    FlightLog,
    position_rmse_m,
    read_flight_log,
    steady_state_mask,
)
from asmc_offboard.mission import SegmentKind


def synthetic_rows(n: int = 500, dt: float = 0.02, err_x: float = 0.03):
    """A hold (segment 0) then a trajectory (segment 1) with a constant 3 cm x error."""
    rows = []
    for k in range(n):
        t = k * dt
        row = [math.nan] * len(COLUMNS)
        row[:5] = [100.0 + t, t, dt, 0 if t < 2.0 else 1,
                   SEGMENT_KIND_CODES[SegmentKind.HOLD if t < 2.0 else SegmentKind.TRAJECTORY]]
        ref = np.array([math.sin(0.5 * t), 1 - math.cos(0.5 * t), 1.0])
        for j, a in enumerate("xyz"):
            row[COLUMN_INDEX[f"ref_{a}_m"]] = ref[j]
            row[COLUMN_INDEX[f"pos_{a}_m"]] = ref[j] + (err_x if a == "x" else 0.0)
            row[COLUMN_INDEX[f"err_{a}_m"]] = err_x if a == "x" else 0.0
            for name in (f"ref_v{a}_m_s", f"ref_a{a}_m_s2", f"vel_{a}_m_s", f"s_{a}",
                         f"gamma_hat_{a}", f"c_hat_{a}", f"acc_cmd_{a}_m_s2"):
                row[COLUMN_INDEX[name]] = 0.0
        for a in ("roll", "pitch", "yaw"):
            row[COLUMN_INDEX[f"{a}_rad"]] = 0.0
            row[COLUMN_INDEX[f"rate_{a}_rad_s"]] = 0.0
            row[COLUMN_INDEX[f"{a}_cmd_rad"]] = 0.0
        row[COLUMN_INDEX["ref_yaw_rad"]] = 0.0
        row[COLUMN_INDEX["thrust_n"]] = 6.38
        row[COLUMN_INDEX["thrust_norm"]] = 0.5
        row[COLUMN_INDEX["thrust_saturation"]] = 0
        row[COLUMN_INDEX["link_age_s"]] = 0.001
        rows.append(row)
    return rows


def write_log(directory, rows, **meta):
    with FlightLog(directory, {"mission": "synthetic", "level": "attitude", **meta}) as log:
        for r in rows:
            log.write_values(r)
    return directory


def test_that_a_log_round_trips_with_nans_and_meta(tmp_path):
    rows = synthetic_rows(50)
    log = FlightLog(tmp_path / "l", {"mission": "m"}).open()
    for r in rows:
        log.write_values(r)
    log.close(exit_reason="finished")
    data, meta = read_flight_log(tmp_path / "l")
    assert meta["rows"] == 50 and meta["exit_reason"] == "finished" and meta["mission"] == "m"
    assert data["t_boot_s"][10] == pytest.approx(100.2)
    assert math.isnan(data["torque_roll_n_m"][0])
    assert list(data) == list(COLUMNS)


def test_that_a_row_of_the_wrong_length_is_refused(tmp_path):
    with FlightLog(tmp_path / "l") as log, pytest.raises(ValueError, match="expected"):
        log.write_values([1.0, 2.0])


def test_that_rows_reach_the_disk_before_close_and_a_torn_last_line_is_dropped(tmp_path):
    log = FlightLog(tmp_path / "l", flush_every_s=0.0).open()
    for r in synthetic_rows(20):
        log.write_values(r)
    # not closed (as after SIGKILL): the flushed rows are readable
    text = (tmp_path / "l" / "flight.csv").read_text()
    assert text.count("\n") == 21
    (tmp_path / "l" / "flight.csv").write_text(text + "1.0,2.0,3")  # torn write
    data, _ = read_flight_log(tmp_path / "l" / "flight.csv")
    assert len(data["t_boot_s"]) == 20
    log.close()


def test_that_a_missing_or_foreign_file_is_named(tmp_path):
    with pytest.raises(AsmcError, match="no flight log here"):
        read_flight_log(tmp_path)
    (tmp_path / "flight.csv").write_text("a,b\n1,2\n")
    with pytest.raises(AsmcError, match="not an asmc-offboard flight log"):
        read_flight_log(tmp_path)


def test_that_the_steady_state_window_skips_the_settling_and_the_exit():
    data = {k: np.array(v) for k, v in zip(COLUMNS, zip(*synthetic_rows(500)))}
    m = steady_state_mask(data, settle_s=4.0, trim_end_s=2.0)
    t = data["t_mission_s"][m]
    assert t[0] == pytest.approx(6.0) and t[-1] == pytest.approx(9.98 - 2.0)
    assert position_rmse_m(data, m) == pytest.approx(0.03)


def test_that_report_prints_the_simulate_metrics_and_writes_figures(tmp_path, capsys):
    write_log(tmp_path / "log", synthetic_rows(500), exit_reason="finished")
    rc = main(["report", str(tmp_path / "log"), "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["trajectory_steady_state_rmse_m"] == pytest.approx(0.03)
    m = doc["controllers"]["asmc (attitude)"]
    assert m["axes"]["x"]["rmse_m"] == pytest.approx(0.03)
    assert m["axes"]["y"]["rmse_m"] == pytest.approx(0.0)
    assert [s["kind"] for s in doc["segments"]] == ["hold", "trajectory"]
    names = {p.name for p in (tmp_path / "log" / "report").glob("*.png")}
    assert {"path_3d.png", "position.png", "errors.png", "controls.png"} <= names
    assert "gains.png" not in names  # this log's switching gains are all zero: nothing to draw


def test_that_check_validates_previews_and_reports_bad_missions(tmp_path, capsys):
    rc = main(["check", "configs/missions/rising_circle.yaml", "--out", str(tmp_path / "p.png")])
    out = capsys.readouterr().out
    assert rc == 0 and "OK" in out and (tmp_path / "p.png").stat().st_size > 10_000
    bad = tmp_path / "bad.yaml"
    bad.write_text("segments:\n  - {kind: takeoff, altitude_m: -1}\n")
    assert main(["check", str(bad), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml: segment 0 (takeoff): key 'altitude_m'" in err
    steep = tmp_path / "steep.yaml"
    steep.write_text("segments:\n  - {kind: takeoff, altitude_m: 1}\n"
                     "  - {kind: trajectory, shape: circle, radius_m: 3, omega_rad_s: 2.0,"
                     " duration_s: 10}\nsafety: {max_speed_m_s: 10, geofence_enu_m:"
                     " {x: [-9, 9], y: [-9, 9]}}\n")
    assert main(["check", str(steep), "--no-plot"]) == 1
    assert "INFEASIBLE: horizontal acceleration" in capsys.readouterr().out


def test_that_a_named_row_fills_its_columns_by_name_and_checks_vector_lengths(tmp_path):
    from asmc_offboard.flight.log import INNER_NOT_RUN, LogRow
    nan3 = (math.nan,) * 3
    row = dict(t_boot_s=1.0, t_mission_s=0.5, dt_s=0.02, segment=1,
               segment_kind=SEGMENT_KIND_CODES[SegmentKind.TRAJECTORY],
               ref_pos_enu_m=(1.0, 2.0, 3.0), ref_vel_enu_m_s=nan3, ref_acc_enu_m_s2=nan3,
               ref_yaw_rad=0.1, pos_enu_m=(1.5, 2.0, 3.0), vel_enu_m_s=nan3, euler_rad=nan3,
               body_rates_flu_rad_s=nan3, err_enu_m=(0.5, 0.0, 0.0), s=nan3, gamma_hat=nan3,
               c_hat=nan3, acc_cmd_enu_m_s2=nan3, thrust_n=6.4, thrust_norm=0.5,
               thrust_saturation=0, att_cmd_rad=nan3, inner=INNER_NOT_RUN, link_age_s=0.01,
               att_sent_rad=(0.01, -0.02))
    with FlightLog(tmp_path) as log:
        log.write(LogRow(**row))
    data, _ = read_flight_log(tmp_path)
    assert data["ref_z_m"][0] == 3.0 and data["err_x_m"][0] == 0.5
    assert data["pitch_sp_rad"][0] == -0.02 and data["thrust_n"][0] == 6.4
    assert data["segment_kind"][0] == SEGMENT_KIND_CODES[SegmentKind.TRAJECTORY]
    assert math.isnan(data["torque_yaw_n_m"][0])
    with pytest.raises(ValueError, match="pos_enu_m has 2 values, expected 3"):
        LogRow(**{**row, "pos_enu_m": (1.0, 2.0)}).values()


def _written_csv(directory):
    """flight.csv of a log of `synthetic_rows` written to ``directory``."""
    with FlightLog(directory) as log:
        for r in synthetic_rows():
            log.write_values(r)
    return directory / "flight.csv"


def test_that_a_log_written_before_the_segment_kind_rename_reads_the_same(tmp_path):
    csv = _written_csv(tmp_path)
    text = csv.read_text()
    csv.write_text(text.replace(",segment_kind,", ",phase,", 1))
    data, _ = read_flight_log(tmp_path)
    assert position_rmse_m(data, steady_state_mask(data)) == pytest.approx(0.03)


def test_that_a_log_with_torque_columns_spelled_nm_reads_as_n_m(tmp_path):
    csv = _written_csv(tmp_path)
    header, rest = csv.read_text().split("\n", 1)
    assert "torque_roll_n_m" in header
    csv.write_text(header.replace("_n_m", "_nm") + "\n" + rest)
    old, _ = read_flight_log(tmp_path)
    csv.write_text(header + "\n" + rest)
    new, _ = read_flight_log(tmp_path)
    for axis in ("roll", "pitch", "yaw"):
        np.testing.assert_array_equal(old[f"torque_{axis}_n_m"], new[f"torque_{axis}_n_m"])
        assert f"torque_{axis}_nm" not in old


def test_that_meta_json_names_the_segment_kind_codes(tmp_path):
    import json

    write_log(tmp_path / "l", synthetic_rows(10))
    codes = json.loads((tmp_path / "l" / "meta.json").read_text())["segment_kind_codes"]
    assert codes == {str(c): k.value for k, c in SEGMENT_KIND_CODES.items()}
    assert codes[str(SEGMENT_KIND_CODES[SegmentKind.TRAJECTORY])] == "trajectory"


@pytest.mark.parametrize(("level", "absent", "present"), [
    ("attitude", ("torque_roll_n_m", "rate_cmd_yaw_rad_s", "c_hat_pitch"), ("roll_sp_rad",)),
    ("rates", ("roll_sp_rad", "pitch_sp_rad"), ("torque_roll_n_m", "c_hat_yaw")),
])
def test_that_a_log_keeps_only_its_levels_columns_and_meta_lists_them(tmp_path, level, absent,
                                                                      present):
    rows = synthetic_rows(20)
    write_log(tmp_path / "l", rows, level=level)
    data, meta = read_flight_log(tmp_path / "l")
    header = (tmp_path / "l" / "flight.csv").read_text().splitlines()[0].split(",")
    assert meta["columns"] == header == list(data)
    assert len(header) == len(COLUMNS) - len(meta["columns_omitted"]["columns"])
    assert not set(absent) & set(header) and set(present) <= set(header)
    assert set(absent) <= set(meta["columns_omitted"]["columns"])
    assert data["t_boot_s"][10] == pytest.approx(100.2)   # values stay in their columns
    assert data["thrust_n"][3] == pytest.approx(6.38)


def test_that_report_reads_a_log_without_the_inner_loop_columns(tmp_path):
    from asmc_offboard.cli.report_cmd import logged_flight

    write_log(tmp_path / "l", synthetic_rows(50), level="attitude")
    data, _ = read_flight_log(tmp_path / "l")
    flight = logged_flight(data, np.ones(6))
    assert flight.u.shape == (50, 4)
    assert np.all(flight.u[:, 1:] == 0.0) and flight.u[0, 0] == pytest.approx(6.38)
