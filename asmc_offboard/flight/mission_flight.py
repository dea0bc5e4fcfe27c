"""One mission flown over an open link: `fly_mission` ties link, session, pilot and flight log
together for the CLI and the tests (the link budget on a serial link, the log's metadata, Ctrl-C
and SIGTERM)."""

from __future__ import annotations

import asyncio
import dataclasses
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from asmc_offboard.config import ControllerConfig, VehicleParams
from asmc_offboard.control.asmc import ControllerKind
from asmc_offboard.errors import (
    AsmcError,
    SessionInterrupted,
    SetpointUnsupported,
    VehicleTakenOver,
)
from asmc_offboard.flight.actions import ActionRunner
from asmc_offboard.flight.autopilot_pilot import (
    AUTOPILOT_CONTROLLER,
    AUTOPILOT_MIN_RATE_HZ,
    AutopilotPilot,
)
from asmc_offboard.flight.log import FlightLog
from asmc_offboard.flight.pilot import AsmcPilot
from asmc_offboard.flight.rate_need import (
    ControlRateNeed,
    min_control_rate_hz,
    plan_serial_link,
)
from asmc_offboard.flight.session import OffboardSession
from asmc_offboard.flight.settings import OffboardConfig
from asmc_offboard.flight.status import Console
from asmc_offboard.flight.types import CommandLevel, Phase, SessionResult
from asmc_offboard.link.base import MOTOR_OUTPUT_RATE_HZ, Link
from asmc_offboard.mission import Mission, SegmentKind

MIN_TAKEOFF_HEIGHT_M = 0.5


def takeoff_height_m(mission: Mission) -> float:
    """The height [m] an ArduPilot GUIDED takeoff climbs to before position targets take over
    (--controller autopilot): the end of the mission's first takeoff segment, at least
    MIN_TAKEOFF_HEIGHT_M; that minimum for a mission without one."""
    for seg in mission.segments:
        if seg.kind is SegmentKind.TAKEOFF:
            return max(float(seg.end_enu_m[2] - seg.start_enu_m[2]), MIN_TAKEOFF_HEIGHT_M)
    return MIN_TAKEOFF_HEIGHT_M


async def fly_mission(link: Link, mission: Mission, level: CommandLevel, offboard: OffboardConfig,
                      log_dir: str | Path | None = None,
                      status: Callable[[str], None] | None = None, *,
                      controller: ControllerConfig, vehicle: VehicleParams,
                      handle_signals: bool = True,
                      kind: ControllerKind | str = ControllerKind.ASMC,
                      console: Console | None = None,
                      ) -> tuple[SessionResult, AsmcPilot | AutopilotPilot]:
    """Fly ``mission`` over an open ``link``; Ctrl-C / SIGTERM end it into LAND.

    On a serial link (``/dev/ttyX,BAUD``) the telemetry rate is lowered to what the baud rate
    carries (`link.budget`, printed to stderr); if that is below what the controller's gains need
    (`min_control_rate_hz`) it raises `LinkTooSlow` before asking anything of the vehicle. On
    every link the session refuses to arm if the rate measured while streaming is below it.

    ``kind`` "autopilot" (`AUTOPILOT_CONTROLLER`) flies the autopilot's own position controller
    on the mission's reference (`AutopilotPilot`); a link that cannot send position targets
    (`Link.position_target_refusal`) raises `SetpointUnsupported` before anything is asked of
    the vehicle.

    Returns the session result and the pilot (its ``errors_m`` for summaries). The flight log
    (if ``log_dir``) is closed with the exit reason on every path.
    """
    by_autopilot = kind == AUTOPILOT_CONTROLLER  # a str; the other three are ControllerKinds
    if by_autopilot:
        refusal = link.position_target_refusal()
        if refusal is not None:
            raise SetpointUnsupported(refusal)
    name = AUTOPILOT_CONTROLLER if by_autopilot else ControllerKind(kind).value
    meta = {"mission": mission.name, "mission_file": mission.source, "level": level.value,
            "autopilot": link.autopilot.value, "url": link.url,
            "offboard_config": offboard.source, "controller": name}
    if by_autopilot:
        meta["setpoint"] = "SET_POSITION_TARGET_LOCAL_NED"
        need = ControlRateNeed(AUTOPILOT_MIN_RATE_HZ, "reference stream (the autopilot's own "
                               "position controller)", 0.0)
    else:
        need = min_control_rate_hz(controller, level, offboard, kind)
    meta["min_control_rate_hz"] = round(need.min_rate_hz, 2)
    telemetry_rate_hz = offboard.telemetry_rate_hz(level)
    log = FlightLog(log_dir, meta).open() if log_dir is not None else None
    try:
        # a serial link: stream at what its baud rate carries, or refuse before anything is
        # asked of the vehicle (no stream request, no mode change, no arming)
        plan = plan_serial_link(link.url, telemetry_rate_hz, need,
                                signed=link.signing is not None)
        if plan is not None:
            telemetry_rate_hz = plan.rate_hz
            print(plan.describe(), file=sys.stderr, flush=True)
        if log is not None:
            log.meta["telemetry_rate_hz"] = telemetry_rate_hz
            if plan is not None:
                log.meta["link_plan"] = {
                    "baud": plan.baud, "signed": plan.signed, "rate_hz": plan.rate_hz,
                    "max_telemetry_hz": round(plan.max_telemetry_hz, 2),
                    "max_setpoint_hz": round(plan.max_setpoint_hz, 2),
                    "downlink_load": round(plan.downlink_load, 3),
                    "uplink_load": round(plan.uplink_load, 3)}
        pilot = (AutopilotPilot(mission, log) if by_autopilot else
                 AsmcPilot(mission, level, offboard, controller, vehicle, log, kind))
        console = console if console is not None else Console()
        actions = None
        if mission.actions.actions:
            # every parameter an action sets is read now, before anything is armed: one the
            # vehicle lacks refuses the mission (MissionError, exit 2)
            actions = ActionRunner(mission, link, console.say)
            await actions.prepare(offboard.session.command_timeout_s)
            if log is not None:
                log.meta.update(actions.record())
    except BaseException as exc:
        if log is not None:
            log.close(exit_reason="error", exit_detail=f"{type(exc).__name__}: {exc}")
        raise
    options = dataclasses.replace(offboard.session, level=level,
                                  pilot_params=pilot.wanted_params(link.autopilot),
                                  telemetry_rate_hz=telemetry_rate_hz,
                                  min_telemetry_rate_hz=need.min_rate_hz,
                                  position_targets=by_autopilot,
                                  takeoff_height_m=takeoff_height_m(mission),
                                  motor_output_rate_hz=MOTOR_OUTPUT_RATE_HZ)
    session = OffboardSession(link, options, log, status, console, actions)
    loop = asyncio.get_running_loop()
    installed: list[int] = []
    if handle_signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, session.interrupt)
                installed.append(sig)
            except (NotImplementedError, RuntimeError, ValueError):
                pass
    try:
        async with session:
            console.say(f"armed: flying '{mission.name}' ({mission.duration_s:.1f} s, "
                        f"{len(mission.segments)} segments)")
            if log is not None:
                log.meta["telemetry_measured_hz"] = session.measured_telemetry_hz
            await session.fly(pilot)
    except SessionInterrupted:
        pass   # Ctrl-C before the flight began: handed back, result.reason says so
    except VehicleTakenOver:
        pass   # someone else flies it (result.reason, result.takeover say who and when)
    except AsmcError:
        # after arming, a lost link or a refused mode change is the flight's outcome (handed
        # back, result.reason says which); before it, the refusal to fly propagates
        if not session.armed_by_us and not session.taken_over:
            raise
    finally:
        for sig in installed:
            loop.remove_signal_handler(sig)
        if log is not None and session.phase is not Phase.DONE:
            log.close(exit_reason="error")
    return session.result, pilot
