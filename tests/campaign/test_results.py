"""results.json / results.md of a campaign from synthetic logs laid out as the campaign lays
them out (tests/disturbance_logs.py): medians and ranges over runs, ASMC's ratios, and failed
or missing flights shown with their reasons."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from disturbance_logs import write_flight

from asmc_offboard.campaign import results as R
from asmc_offboard.campaign.config import load_campaign
from asmc_offboard.campaign.runner import FLIGHT_RECORD, finished, plan
from asmc_offboard.cli import main

CAMPAIGN = """\
runs: 3
controllers: [asmc, pid, autopilot]
output: {out}
targets:
  - name: px4
    autopilot: px4
    connect: udpin:127.0.0.1:14540
    missions: [payload_step_px4]
"""

# (controller, run) -> the synthetic flight's peak [m] and decay time constant [s]
FLIGHTS = {("asmc", 1): (0.20, 0.5), ("asmc", 2): (0.22, 0.5), ("asmc", 3): (0.30, 0.5),
           ("pid", 1): (0.40, 1.5), ("pid", 2): (0.50, 1.5), ("pid", 3): (0.45, 1.5),
           ("autopilot", 1): (0.35, 1.0), ("autopilot", 2): (0.60, 1.0)}


@pytest.fixture
def flown(tmp_path):
    """The campaign's folders: 8 flights; autopilot run 2 breached, autopilot run 3 refused
    before it flew (only the campaign's record, as when fly exits 2 on its arguments)."""
    path = tmp_path / "c.yaml"
    path.write_text(CAMPAIGN.format(out=tmp_path / "out"))
    campaign = load_campaign(path, check_missions=False)
    for spec in plan(campaign, campaign.output):
        key = (spec.controller, spec.run)
        if key in FLIGHTS:
            peak, tau = FLIGHTS[key]
            write_flight(spec.folder, controller=spec.controller, peak_m=peak, tau_s=tau,
                         exit_reason="safety_breach" if key == ("autopilot", 2) else "finished")
        else:
            spec.folder.mkdir(parents=True)
            (spec.folder / FLIGHT_RECORD).write_text(json.dumps({
                "argv": [], "exit_code": 2, "wall_s": 0.4, "timed_out": False,
                "interrupted": False, "output_tail": [
                    "asmc-offboard: error: argument --controller: invalid choice: 'autopilot'"]}))
    return campaign, path


def test_that_every_flight_is_collected_with_its_exit_and_events(flown):
    campaign, _ = flown
    specs = plan(campaign, campaign.output)
    flights = R.collect(specs, campaign.windows)
    assert len(flights) == 9
    by = {(f["controller"], f["run"]): f for f in flights}
    assert by[("asmc", 1)]["exit_reason"] == "finished" and len(by[("asmc", 1)]["events"]) == 2
    assert by[("asmc", 1)]["events"][0]["peak_m"] == pytest.approx(0.20, abs=1e-6)
    assert by[("autopilot", 2)]["exit_reason"] == "safety_breach"
    refused = by[("autopilot", 3)]
    assert refused["exit_reason"] == "no_log" and refused["exit_code"] == 2
    assert "invalid choice: 'autopilot'" in refused["exit_detail"]
    # the hold (5-35 s) of the synthetic flight: its error is what the RMSE measures
    assert by[("asmc", 1)]["rmse_m"] > 0.01
    assert [finished(s.folder) for s in specs].count(True) == 8


def test_that_the_summary_has_medians_ranges_and_asmc_ratios(flown):
    campaign, _ = flown
    flights = R.collect(plan(campaign, campaign.output), campaign.windows)
    rows = R.summarise(flights, campaign.controllers)
    assert [(r["event"], r["what"]) for r in rows] == [(None, "whole flight"),
                                                        (0, "#0 SIH_MASS=1.3"), (1, "#2 SIH_MASS=1.0")]
    first = rows[1]
    asmc, pid, ap = (first["controllers"][c] for c in ("asmc", "pid", "autopilot"))
    assert asmc["peak_m"]["median"] == pytest.approx(0.22, abs=1e-6)
    assert (asmc["peak_m"]["min"], asmc["peak_m"]["max"]) == pytest.approx((0.20, 0.30), abs=1e-6)
    assert pid["peak_m"]["median"] == pytest.approx(0.45, abs=1e-6)
    # only the finished autopilot flight counts; the other two are named
    assert ap["finished"] == 1 and ap["peak_m"]["n"] == 1
    assert ap["not_finished"] == ["run 2: safety_breach", "run 3: no_log"]
    assert first["ratios"]["pid"]["peak_m"] == pytest.approx(0.22 / 0.45, abs=1e-6)
    assert first["ratios"]["autopilot"]["peak_m"] == pytest.approx(0.22 / 0.35, abs=1e-6)
    # recovery: 0.01 + (p − 0.01) exp(−t/τ) = 0.05 at t = τ ln((p − 0.01) / 0.04)
    assert asmc["recovery_s"]["median"] == pytest.approx(0.5 * math.log(0.21 / 0.04), abs=0.021)
    assert pid["recovery_s"]["median"] == pytest.approx(1.5 * math.log(0.44 / 0.04), abs=0.021)


def test_that_a_flight_that_never_recovers_counts_as_not_recovered():
    ev = {"event": {"index": 0, "what": "X"}, "peak_m": 0.5, "rmse_after_m": 0.3, "recovery_s": None,
          "thrust_tv_per_s": 0.1, "thrust_hf_fraction": 0.2}
    ok = dict(ev, recovery_s=2.0)
    flights = [{"target": "t", "mission": "m", "controller": "asmc", "run": k,
                "exit_reason": "finished", "rmse_m": 0.1, "events": [e]}
               for k, e in ((1, ev), (2, ev), (3, ok))]
    (row,) = [r for r in R.summarise(flights, ["asmc"]) if r["event"] == 0]
    cell = row["controllers"]["asmc"]
    assert cell["not_recovered"] == 2 and math.isinf(cell["recovery_s"]["median"])
    assert R._cell(cell, "recovery_s", ".2f") == "not rec. [2.00–not rec.] (2 not recovered)"


def test_that_report_only_writes_results_and_a_compare_figure(flown, capsys):
    campaign, path = flown
    assert main(["campaign", str(path), "--report-only"]) == 0
    out = campaign.output
    assert "9 flights, 7 finished" in capsys.readouterr().out
    doc = json.loads((out / "results.json").read_text())
    assert len(doc["flights"]) == 9 and doc["controllers"] == ["asmc", "pid", "autopilot"]
    md = (out / "results.md").read_text()
    assert "9 flights: 7 finished, 2 not" in md
    assert "| px4 | payload_step_px4 | autopilot | 2 | safety_breach |" in md
    assert "| px4 | payload_step_px4 | autopilot | 3 | no_log | asmc-offboard: error: argument" in md
    (peak,) = [ln for ln in md.split("## Peak deviation [m]")[1].split("\n## ")[0].splitlines()
               if ln.startswith("| px4 | payload_step_px4 | #0 SIH_MASS=1.3")]
    cells = [c.strip() for c in peak.strip("|").split("|")]
    assert cells[3] == "0.220 [0.200–0.300]"
    assert cells[4] == "0.450 [0.400–0.500]"
    assert cells[5].startswith("0.350 (2 of 3 not finished: run 2: safety_breach, run 3: no_log)")
    assert cells[6:] == ["0.49", "0.63"]   # asmc/pid, asmc/autopilot
    assert "## Thrust power above 5 Hz [fraction]" in md and "## Recovery time [s]" in md
    assert "## Motor outputs' mean, total variation per second [1/s]" in md
    # strict JSON: no NaN (the autopilot's Γ̂ is null)
    assert "NaN" not in (out / "results.json").read_text()
    assert (out / "px4" / "payload_step_px4" / "compare.png").stat().st_size > 20_000
    compare = json.loads((out / "px4" / "payload_step_px4" / "compare.json").read_text())
    assert len(compare["flights"]) == 8   # every flight with rows, the breached one too


def test_that_an_absent_output_reports_every_flight_as_not_flown(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text(CAMPAIGN.format(out=tmp_path / "none"))
    assert main(["campaign", str(path), "--report-only", "--no-plots"]) == 0
    md = (tmp_path / "none" / "results.md").read_text()
    assert md.count("| not_flown |") == 9
    assert "No accepted mission action in these flights" in md
    assert not list(Path(tmp_path / "none").rglob("*.png"))


@pytest.mark.parametrize("meta, done", [
    ({"exit_reason": "finished", "rows": 800}, True),
    ({"exit_reason": "safety_breach", "rows": 60}, True),      # its own end: a result
    ({"exit_reason": "interrupted", "rows": 300}, False),      # stopped by the campaign
    ({"exit_reason": "no_heartbeat", "rows": 0}, False),       # refused before it flew
    ({"rows": 0}, False),                                       # fly was killed while flying
])
def test_that_only_a_flight_that_ended_on_its_own_is_not_flown_again(tmp_path, meta, done):
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    assert finished(tmp_path) is done
    assert not finished(tmp_path / "absent")
