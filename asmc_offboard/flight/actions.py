"""A mission's timed actions in flight: sent in the background, answered, logged, undone.

`ActionRunner` is what `fly_mission` hands the session for a mission with actions
(mission/actions.py):

* ``prepare()`` (before the session, so before arming) reads every parameter an action sets: a
  parameter the vehicle does not have, or an integer parameter given a fraction, is a
  `MissionError` naming the file, the action and the key (exit 2, nothing armed). The values read
  are what ``restore_params`` puts back.
* ``tick(mission_time_s, segment_index)``, once per control cycle, queues the actions now due
  (``due_s`` reached, or their segment begun) and returns at once: one background task sends them
  in order. A PARAM_SET is answered by the PARAM_VALUE echoing the new value (`Link.set_param`),
  a COMMAND_LONG by its COMMAND_ACK; each waits at most ``timeout_s`` (2.5 s). The control loop
  never waits for either. With ``on_refused: hold`` a refused or unanswered action makes ``tick``
  return why, and the session ends the flight (`ExitReason.ACTION_REFUSED`, hand-back HOLD).
* ``stop()`` ends the background task when the flight loop ends (an action still waiting is
  ``timeout``, one never sent ``not_sent``); ``restore()`` after the hand-back sets every
  parameter an action set back to the value read before the flight, on every exit where the
  link still carries commands (not after a takeover, when it sends nothing; not with the
  heartbeat lost).

Times (``due_s``, ``sent_s``, ``ack_s``) are mission time, flight.csv's ``t_mission_s`` clock: the
mission time of the newest control cycle when the action was sent or answered (one telemetry
sample's resolution). ``record()`` is meta.json's ``actions`` and ``params_restored``.
"""

from __future__ import annotations

import asyncio
import collections
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

from asmc_offboard.errors import (
    CommandRejected,
    ControlRelinquished,
    LinkTimeout,
    MissionError,
)
from asmc_offboard.link.base import Link
from asmc_offboard.mission import ActionKind, Mission, MissionAction, OnRefused
from asmc_offboard.mission.actions import GRIPPER_ACTIONS, GRIPPER_INSTANCE

ACTION_TIMEOUT_S = 2.5   # wall time an action waits for its PARAM_VALUE / COMMAND_ACK
MAV_CMD_DO_SET_SERVO = 183
MAV_CMD_DO_GRIPPER = 211
ACCEPTED, REFUSED, TIMEOUT, NOT_SENT = "accepted", "refused", "timeout", "not_sent"


@dataclass
class ActionRecord:
    """meta.json's account of one action (the contract of docs/missions.md)."""

    index: int
    kind: str
    what: str
    due_s: float
    sent_s: float | None = None
    ack_s: float | None = None
    result: str = NOT_SENT
    detail: str = ""


class ActionRunner:
    """Sends one mission's actions over ``link``; see the module docstring."""

    def __init__(self, mission: Mission, link: Link, say: Callable[[str], None],
                 timeout_s: float = ACTION_TIMEOUT_S) -> None:
        self.mission = mission
        self.spec = mission.actions
        self.link = link
        self.say = say
        self.timeout_s = float(timeout_s)
        self.records = [ActionRecord(a.index, a.kind.value, a.what, round(a.due_s, 4))
                        for a in self.spec.actions]
        self.found: dict[str, int | float] = {}   # parameter -> value read before the flight
        self.restored: list[dict[str, object]] = []
        self._pending = collections.deque(sorted(self.spec.actions,
                                                 key=lambda a: (a.due_s, a.index)))
        self._queue: asyncio.Queue[MissionAction] = asyncio.Queue()
        self._task: asyncio.Task | None = None
        self._now_s = math.nan
        self._hold: str | None = None

    # ------------------------------------------------------------------ before the flight

    async def prepare(self, timeout_s: float) -> None:
        """Read each parameter an action sets (refusing a mission the vehicle cannot fly)."""
        for a in self.spec.actions:
            if a.kind is not ActionKind.SET_PARAM or a.param_name in self.found:
                continue
            where = f"{self.mission.source}: action {a.index} (set_param): key 'set_param.name'"
            try:
                value = await self.link.get_param(a.param_name, timeout_s)
            except LinkTimeout:
                raise MissionError(f"{where}: the vehicle at {self.link.url} has no parameter "
                                   f"{a.param_name} (no PARAM_VALUE within {timeout_s:g} s); "
                                   "allowed: a parameter of this autopilot") from None
            self.found[a.param_name] = value
        for a in self.spec.actions:
            if (a.kind is ActionKind.SET_PARAM and isinstance(self.found[a.param_name], int)
                    and not float(a.param_value).is_integer()):
                raise MissionError(f"{self.mission.source}: action {a.index} (set_param): key "
                                   f"'set_param.value': {a.param_value!r}: {a.param_name} is an "
                                   "integer parameter on the vehicle; allowed an integer")
        if self.found:
            self.say("actions: read " + ", ".join(f"{k} = {v:g}" for k, v in self.found.items()))

    # ------------------------------------------------------------------ in flight

    def tick(self, mission_time_s: float, segment_index: int) -> str | None:
        """Queue the actions due at this cycle; why to hold (on_refused: hold), else None."""
        self._now_s = mission_time_s
        while self._pending and (mission_time_s >= self._pending[0].due_s - 1e-9
                                 or (self._pending[0].at_segment is not None
                                     and segment_index >= self._pending[0].at_segment)):
            self._queue.put_nowait(self._pending.popleft())
            if self._task is None:
                self._task = asyncio.ensure_future(self._worker())
        return self._hold

    async def _worker(self) -> None:
        while True:
            action = await self._queue.get()
            await self._run(action)

    async def _run(self, a: MissionAction) -> None:
        rec = self.records[a.index]
        rec.sent_s = _t(self._now_s)
        try:
            rec.detail = await self._send(a)
            rec.result = ACCEPTED
        except CommandRejected as exc:
            rec.result, rec.detail = REFUSED, str(exc)
        except ValueError as exc:   # a value the parameter's type cannot carry
            rec.result, rec.detail = REFUSED, str(exc)
        except LinkTimeout as exc:
            rec.result, rec.detail = TIMEOUT, str(exc)
        except ControlRelinquished as exc:
            rec.result, rec.sent_s, rec.detail = NOT_SENT, None, str(exc)
        except Exception as exc:  # noqa: BLE001 - one action's failure must not stop the rest
            rec.result, rec.detail = REFUSED, f"{type(exc).__name__}: {exc}"
        if rec.result in (ACCEPTED, REFUSED):
            rec.ack_s = _t(self._now_s)
        late = "" if rec.sent_s is None else f" (due {rec.due_s:.2f} s, sent {rec.sent_s:.2f} s)"
        self.say(f"action {a.index} {a.what}: {rec.result}{late}"
                 + (f": {rec.detail}" if rec.result != ACCEPTED else ""))
        if rec.result in (REFUSED, TIMEOUT) and self.spec.on_refused is OnRefused.HOLD:
            self._hold = self._hold or f"action {a.index} {a.what} {rec.result}: {rec.detail}"

    async def _send(self, a: MissionAction) -> str:
        """The action on the wire and its answer; its detail for the record."""
        if a.kind is ActionKind.SET_PARAM:
            echoed = await self.link.set_param(a.param_name, a.param_value, self.timeout_s)
            return f"PARAM_VALUE {a.param_name} = {echoed:g}"
        if a.kind is ActionKind.GRIPPER:
            params = (float(GRIPPER_INSTANCE), float(GRIPPER_ACTIONS[a.gripper]))
            ack = await self.link.command_long(MAV_CMD_DO_GRIPPER, params, self.timeout_s)
        else:
            params = (float(a.servo_channel), float(a.servo_pwm_us))
            ack = await self.link.command_long(MAV_CMD_DO_SET_SERVO, params, self.timeout_s)
        return f"COMMAND_ACK {ack.result_name}"

    async def stop(self) -> None:
        """End the background task (the flight loop ended); what was not answered says so."""
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            try:
                await asyncio.wait_for(task, self.timeout_s)
            except (asyncio.CancelledError, TimeoutError):
                pass
        for rec in self.records:
            if rec.sent_s is not None and rec.ack_s is None and rec.result == NOT_SENT:
                rec.result = TIMEOUT
                rec.detail = "no answer before the flight ended"
            elif rec.sent_s is None and rec.result == NOT_SENT and not rec.detail:
                rec.detail = "not sent: the flight ended first"

    # ------------------------------------------------------------------ after the flight

    async def restore(self, link_usable: bool, why_not: str = "") -> None:
        """Set every parameter an action set back to its value before the flight, the last one
        set first (undone in reverse: SIM_ENGINE_FAIL before SIM_ENGINE_MUL, so no motor is
        ever at the default factor 0 while still selected)."""
        if not self.spec.restore_params:
            return
        sent = {self.spec.actions[r.index].param_name for r in self.records
                if r.kind == ActionKind.SET_PARAM.value and r.sent_s is not None}
        for name in reversed(self.spec.param_names):
            if name not in sent:
                continue
            value = self.found[name]
            entry: dict[str, object] = {"name": name, "value": value}
            if not link_usable:
                entry.update(result=NOT_SENT, detail=why_not)
            else:
                try:
                    await self.link.set_param(name, value, self.timeout_s)
                    entry.update(result=ACCEPTED, detail="")
                except (CommandRejected, ValueError) as exc:
                    entry.update(result=REFUSED, detail=str(exc))
                except LinkTimeout as exc:
                    entry.update(result=TIMEOUT, detail=str(exc))
                except ControlRelinquished as exc:
                    entry.update(result=NOT_SENT, detail=str(exc))
            self.restored.append(entry)
            self.say(f"restore {name} = {value:g}: {entry['result']}"
                     + (f" ({entry['detail']})" if entry["detail"] else ""))

    def summary(self) -> str:
        """One line: how many actions ended how."""
        counts = collections.Counter(r.result for r in self.records)
        return "actions: " + ", ".join(f"{counts[k]} {k}" for k in
                                       (ACCEPTED, REFUSED, TIMEOUT, NOT_SENT) if counts[k])

    def record(self) -> dict[str, object]:
        """meta.json's ``actions`` and ``params_restored`` (and the mission's choices)."""
        return {"actions": [asdict(r) for r in self.records],
                "params_restored": list(self.restored),
                "actions_on_refused": self.spec.on_refused.value,
                "actions_restore_params": self.spec.restore_params}


def _t(t_s: float) -> float | None:
    return None if not math.isfinite(t_s) else round(t_s, 4)
