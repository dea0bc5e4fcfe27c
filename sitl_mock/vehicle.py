"""`MockVehicle`: the mock autopilot as one object (links + autopilot + physics + clock).

Use it in-process::

    with MockVehicle(MockOptions(autopilot="px4", connect=("udpout:127.0.0.1:14540",),
                                 speedup=10, **bundled_configs())) as v:   # sitl_mock.cli
        ...            # a client talks to it over the socket; v.counters(), v.events()

or through the CLI (`sitl_mock.cli`), which calls `run()` in the main thread.

The loop, one autopilot tick at a time (``tick_s`` of simulated time, default 2 ms):

1. read every link; messages that passed the protocol checks are applied *now*, at the current
   sim time ``t`` (their effects start with this tick);
2. the personality checks its failsafes at ``t``, then the autopilot sets the held command;
3. the physics advances ``tick_s`` in 1 kHz steps (`VehicleSim.advance`);
4. telemetry due at the new sim time is sent.

Pacing: sim time runs ``speedup`` x wall time (at most: with ``lockstep`` the clock also waits for
the companion's answer to each position sample, `sitl_mock/lockstep.py`). When ahead, the loop sleeps in ``select`` (waking as
soon as a packet arrives); when the machine cannot keep up, it runs as fast as it can and
re-anchors the clock instead of bursting later (counted as ``overruns``). The simulation itself
never depends on wall time: the same commands applied at the same sim ticks give the same flight
at any speedup; only *when* (in sim time) a client's packet lands depends on speedup x latency.
"""

from __future__ import annotations

import csv
import threading
import time
from pathlib import Path
from typing import Self

from asmc_offboard.config import load_controller, load_vehicle
from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.sim.vehicle_sim import VehicleSim
from sitl_mock.ardupilot import CopterAutopilot
from sitl_mock.autopilot import AutopilotCore, AutopilotEvent, Nav
from sitl_mock.handlers import MessageHandlers
from sitl_mock.lockstep import Lockstep
from sitl_mock.options import MockOptions
from sitl_mock.protocol import VehicleLink, wait_readable
from sitl_mock.protocol import mavlink as ml
from sitl_mock.px4 import Px4Autopilot
from sitl_mock.realism import RealismModel, RealisticSim, load_realism
from sitl_mock.signing import disable_signing, enable_signing
from sitl_mock.streams import ARDUPILOT_DEFAULT_RATES_HZ, PX4_DEFAULT_RATES_HZ, StreamScheduler
from sitl_mock.telemetry import SUPPORTED, TelemetryBuilder

# what a companion sends in answer to telemetry (what lockstep waits for)
_SETPOINT_IDS = frozenset((ml.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
                           ml.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
                           ml.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT))
REANCHOR_LAG_S = 0.25  # wall seconds behind schedule before the clock is re-anchored
_STOP_JOIN_TIMEOUT_S = 5.0


def _make_sim(opts: MockOptions) -> tuple[VehicleSim | RealisticSim, RealismModel | None]:
    vehicle = load_vehicle(opts.vehicle_path)
    profile = None
    if opts.scenario != "none":
        from asmc_offboard.sim.scenarios import load_scenario
        profile = load_scenario(opts.scenario, opts.scenarios_path,
                                nominal_mass_kg=vehicle.mass_kg).profile
    model = (load_realism(opts.autopilot.value, opts.realism_path) if opts.realism else None)
    sim = VehicleSim(vehicle, load_controller(opts.controller_path), inner=opts.inner,
                     profile=profile, dt_s=opts.physics_dt_s,
                     seed=opts.seed, noise_std=dict(opts.noise_std) or None,
                     drag_1_s=model.drag_1_s if model is not None else 0.0)
    if model is not None:
        sim = RealisticSim(sim, model, opts.tick_s, opts.seed)
    sim.reset(pos_enu_m=(0.0, 0.0, 0.0), yaw_rad=0.0)
    return sim, model


def build_autopilot(opts: MockOptions) -> tuple[AutopilotCore, VehicleSim | RealisticSim,
                                                 RealismModel | None]:
    """The personality on its (realistic or ideal) physics, without sockets or a clock: what
    `MockVehicle` runs, and what the personality tests drive tick by tick."""
    sim, model = _make_sim(opts)
    cls = Px4Autopilot if opts.autopilot is AutopilotKind.PX4 else CopterAutopilot
    ap: AutopilotCore = cls(sim, sim.vehicle, cls.make_params(), opts.resolved_ready_after_s)
    ap.disturbances.seed(opts.seed)   # turbulence: the same flight for the same seed
    if model is not None:
        ap.true_hover_norm = model.hover_norm
        if hasattr(ap, "spool_up_s"):
            ap.spool_up_s = model.spool_up_s
    return ap, sim, model


class MockVehicle:
    """A PX4 or ArduPilot look-alike flying `VehicleSim`; sockets open in `start()`/`run()`."""

    def __init__(self, options: MockOptions) -> None:
        self.options = options
        self.ap, self.sim, self.realism = build_autopilot(options)
        quantum = self.realism.telemetry_quantum_s if self.realism is not None else 0.0
        rates = (PX4_DEFAULT_RATES_HZ if options.autopilot is AutopilotKind.PX4
                 else ARDUPILOT_DEFAULT_RATES_HZ)
        self.links = [VehicleLink(c, options.system_id, options.component_id)
                      for c in options.connect]
        self.streams = [StreamScheduler(rates, SUPPORTED, quantum_s=quantum)
                        for _ in self.links]
        self.telemetry = TelemetryBuilder(self.ap, options.resolved_home)
        self.telemetry.position_jump = options.position_jump
        self.telemetry.yaw_reset = options.yaw_reset
        self.telemetry.position_jump_counted = options.position_jump_counted
        self.handlers = MessageHandlers(self)
        self.lockstep = (Lockstep(options.lockstep_lead_s, options.lockstep_timeout_s)
                         if options.lockstep else None)
        self.overruns = 0
        self.ticks = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._error: BaseException | None = None
        self._log_file = None
        self._log_writer = None
        self._next_log_s = options.log_every_s
        self._events_logged = 0
        self.clock_started = False
        self._last_mode: tuple[int, bool] | None = None  # (custom_mode, armed) at the last send

    # --- lifecycle -----------------------------------------------------------------------------

    def open(self) -> None:
        """Open all sockets (OSError if a port is taken); idempotent."""
        for link in self.links:
            link.open()
        if self.options.signing_key is not None:
            self.set_signing_key(self.options.signing_key)
        if self.options.log_path is not None and self._log_file is None:
            self._open_log(Path(self.options.log_path))

    def set_signing_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """Sign on every link with ``key`` (None: stop signing). As ArduPilot: its first link
        (channel 0) still accepts unsigned messages; PX4's mock links accept none."""
        for i, link in enumerate(self.links):
            if link.mav is None:
                continue
            if key is None:
                disable_signing(link.mav)
            else:
                trusted = i == 0 and self.options.autopilot is AutopilotKind.ARDUPILOT
                enable_signing(link.mav, key, link_id=i, trusted_link=trusted,
                               initial_timestamp=initial_timestamp)

    def close(self) -> None:
        for link in self.links:
            link.close()
        if self._log_file is not None:
            self._write_events()
            self._log_file.close()
            self._log_file = None

    def start(self) -> MockVehicle:
        """Open the sockets and run the loop in a daemon thread."""
        self.open()
        self._stop.clear()
        self._thread = threading.Thread(target=self._thread_main, name="sitl-mock", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the loop (within one tick), join the thread, close the sockets."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=_STOP_JOIN_TIMEOUT_S)
            self._thread = None
        self.close()
        if self._error is not None:
            err, self._error = self._error, None
            raise RuntimeError("sitl-mock loop failed") from err

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _thread_main(self) -> None:
        try:
            self.run()
        except BaseException as exc:  # noqa: BLE001 - re-raised from stop()
            self._error = exc

    def request_stop(self) -> None:
        self._stop.set()

    # --- observation (thread-safe snapshots for tests and the CLI) -----------------------------

    @property
    def sim_time_s(self) -> float:
        return self.sim.t_s

    def counters(self) -> dict[str, int]:
        """Protocol counters summed over links, plus autopilot-level rejections."""
        with self._lock:
            total: dict[str, int] = {}
            for link in self.links:
                for k, v in link.counters.as_dict().items():
                    total[k] = total.get(k, 0) + v
            total["dropped_total"] = sum(lnk.counters.dropped_total() for lnk in self.links)
            for k, v in self.handlers.rejected.items():
                total[f"rejected_{k}"] = v
            total["overruns"] = self.overruns
            if self.lockstep is not None:
                total.update(self.lockstep.stats.as_dict())
            return total

    def events(self) -> list[AutopilotEvent]:
        with self._lock:
            return list(self.ap.events)

    # --- the loop ------------------------------------------------------------------------------

    def run(self) -> None:
        """Run until `request_stop()` / `stop()` (or ``max_sim_s`` of sim time)."""
        self.open()
        opts = self.options
        tick = opts.tick_s
        wall0: float | None = None
        sim0 = 0.0
        if not opts.resolved_wait_for_client:
            self.clock_started = True
        while not self._stop.is_set():
            received = self._poll()
            if not self.clock_started:
                if received or any(lnk.has_peer for lnk in self.links):
                    self.clock_started = True
                else:
                    wait_readable(self.links, 0.05)
                    continue
            if wall0 is None:
                wall0, sim0 = time.monotonic(), self.sim.t_s
            # the tick that starts at sim time t runs once the wall clock reaches t
            target_wall = wall0 + (self.sim.t_s - sim0) / opts.speedup
            now = time.monotonic()
            if now < target_wall:
                wait_readable(self.links, target_wall - now)  # wakes early on a packet
                continue
            if now - target_wall > REANCHOR_LAG_S and not self._lockstep_held():
                self.overruns += 1
                wall0, sim0 = now, self.sim.t_s
            ls = self.lockstep
            if ls is not None:
                if not ls.may_advance(self.sim.t_s + tick, now):
                    wait_readable(self.links, 0.002)  # wakes at once on the answer
                    continue
                if ls.release(now):  # resume at the speed-up from here: no catching up
                    wall0, sim0 = now, self.sim.t_s
            with self._lock:
                self._tick(tick)
            if opts.max_sim_s is not None and self.sim.t_s >= opts.max_sim_s - 1e-9:
                break

    def _companion_answers(self) -> bool:
        """Whether a sample now asks the companion for a setpoint (lockstep): before arming
        (its stream then) and while its setpoints fly the vehicle, not while the vehicle flies
        a behaviour of its own (an ArduPilot GUIDED takeoff that `fly --controller autopilot`
        commands and waits out, streaming nothing: each target would end it)."""
        return not self.ap.armed or self.ap.nav is Nav.EXTERNAL

    def _lockstep_held(self) -> bool:
        return self.lockstep is not None and self.lockstep.holding

    def _poll(self) -> int:
        n = 0
        for i, link in enumerate(self.links):
            msgs = link.poll(i)
            n += len(msgs)
            if msgs:
                with self._lock:
                    self.ap.t_s = self.sim.t_s
                    for rm in msgs:
                        if self.lockstep is not None and rm.msg.get_msgId() in _SETPOINT_IDS:
                            self.lockstep.setpoint_received(self.sim.t_s)
                        self.handlers.dispatch(rm.link_index, rm.msg)
        return n

    def _tick(self, tick_s: float) -> None:
        ap = self.ap
        ap.tick(tick_s)
        self.ticks += 1
        self._flush_statustexts()  # the text explaining a change comes before the HEARTBEAT
        self._send_due()
        if self._log_writer is not None and ap.t_s >= self._next_log_s - 1e-9:
            self._log_row()
            self._next_log_s += self.options.log_every_s

    def _send_due(self) -> None:
        t = self.ap.t_s
        mode_before = self._last_mode
        mode_now = (self.ap.custom_mode(), self.ap.armed)
        for link, sched in zip(self.links, self.streams):
            due = sched.due(t)
            changed = mode_before is not None and mode_now != mode_before
            if changed and ml.MAVLINK_MSG_ID_HEARTBEAT not in due:
                # a mode/arming change shows in HEARTBEAT at once, not up to 1 s later
                due.append(ml.MAVLINK_MSG_ID_HEARTBEAT)
            for msg_id in due:
                try:
                    msg = self.telemetry.build(msg_id)
                except (ValueError, OverflowError):  # a non-finite state cannot be encoded
                    link.counters.send_errors += 1
                    continue
                if msg is not None:
                    link.send(msg)
                    if (self.lockstep is not None
                            and msg_id == ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED
                            and self._companion_answers()):
                        self.lockstep.sample_sent(t)
        self._last_mode = mode_now

    def _flush_statustexts(self) -> None:
        if not self.ap.statustexts:
            return
        texts, self.ap.statustexts = self.ap.statustexts, []
        for severity, text in texts:
            msg = ml.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50])
            for link in self.links:
                link.send(msg)

    def send_to(self, link_index: int, msg: object) -> None:
        self.links[link_index].send(msg)

    # --- trajectory log ------------------------------------------------------------------------

    _LOG_FIELDS = ("t_s", "x_enu_m", "y_enu_m", "z_enu_m", "vx_enu_m_s", "vy_enu_m_s",
                   "vz_enu_m_s", "roll_rad", "pitch_rad", "yaw_rad", "thrust_n", "armed", "nav",
                   "mode")

    def _open_log(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._log_file = path.open("w", newline="", encoding="utf-8")
        self._log_writer = csv.writer(self._log_file)
        self._log_writer.writerow(self._LOG_FIELDS)

    def _log_row(self) -> None:
        st, ap = self.ap.st, self.ap
        self._log_writer.writerow(
            [f"{ap.t_s:.4f}", *(f"{v:.6f}" for v in st.pos_enu_m),
             *(f"{v:.6f}" for v in st.vel_enu_m_s), *(f"{v:.6f}" for v in st.euler_rad),
             f"{st.thrust_n:.5f}", int(ap.armed), ap.nav.value, ap.mode_name()])

    def _write_events(self) -> None:
        path = Path(str(self.options.log_path) + ".events")
        with path.open("w", encoding="utf-8") as f:
            for ev in self.ap.events:
                f.write(f"{ev.t_s:.4f},{ev.text}\n")
