"""The proposed x/y gains (k1 2, k2 1, C2 2, γ 0.5; the defaults until 2026-12-15), for the tests
whose hand-computed answers and measured values were derived with them. Today's defaults fly
faster x/y gains (docs/control-law.md, departure 3)."""

from __future__ import annotations

import dataclasses

from asmc_offboard.config import ControllerConfig

PROPOSED_XY = {"k1": 2.0, "k2": 1.0, "c2": 2.0, "gamma": 0.5}


def proposed_xy(controller: ControllerConfig) -> ControllerConfig:
    """`controller` with the proposed gains on its x and y channels."""
    channels = dict(controller.asmc.channels)
    for axis in ("x", "y"):
        channels[axis] = dataclasses.replace(channels[axis], **PROPOSED_XY)
    return dataclasses.replace(controller, asmc=dataclasses.replace(controller.asmc,
                                                                    channels=channels))
