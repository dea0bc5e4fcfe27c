"""The compare figures colour each controller the same way in every figure."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from asmc_offboard.sim.disturbance_plots import _colour, _legend_label  # noqa: E402


def test_that_a_controller_keeps_its_colour_whichever_controllers_are_drawn():
    # the PX4 campaign of 2026-12-25: no benchmark flight finished, and the autopilot was drawn
    # in the benchmark's colour of the ArduPilot figures
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    without_benchmark: list[str] = []
    with_benchmark: list[str] = []
    got = [_colour(lbl, without_benchmark) for lbl in ("asmc", "pid", "autopilot (run-2)")]
    assert got == [colours[0], colours[1], colours[3]]
    assert _colour("autopilot", with_benchmark) == _colour("autopilot (run-3)", []) == colours[3]
    assert _colour("benchmark", with_benchmark) == colours[2]
    assert _colour("mine", with_benchmark) == colours[4]   # a new name: the next colour


def test_that_each_controller_is_named_once_in_a_legend():
    seen: set[str] = set()
    labels = [_legend_label(lbl, seen) for lbl in ("asmc", "asmc (run-2)", "pid", "pid (run-3)")]
    assert labels == ["asmc", "_nolegend_", "pid", "_nolegend_"]
