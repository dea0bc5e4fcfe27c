"""The autopilot reboots while `fly` prepares to arm: the session notices and does not engage.

Found on real PX4 v1.16 SIH (2026-12-20, /work notes r22 restart1): PX4 killed and restarted
0.3 s after `fly` connected; fly went on, read the new instance's parameters and flew it,
unaware that what it had asked of the old one (stream rates) was gone. Now the vehicle's clock
starting again is a reboot (LinkStats.vehicle_reboots) and the engage stops with a clear error.
Here the mock stands in for it: it is killed while the session streams setpoints waiting for a
position (the first instance never gets ready), and a second one starts on the same address,
as PX4 does (its onboard MAVLink port is fixed; tests/link/test_repin.py covers a new one).
"""

from __future__ import annotations

import asyncio
import subprocess
import sys

import pytest
from conftest_mock import free_port
from e2e_flight import CIRCLE, CONTROLLER, OFFBOARD, VEHICLE

from asmc_offboard.cli.fly_cmd import connect_with_retry
from asmc_offboard.errors import LinkTimeout
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.types import CommandLevel
from asmc_offboard.link.loopback import stop_process
from asmc_offboard.mission import compile_mission

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(120)]


def _mock(port: int, ready_after_s: float, log) -> subprocess.Popen:  # noqa: ANN001
    return subprocess.Popen(
        [sys.executable, "-P", "-m", "sitl_mock", "--autopilot", "px4", "--connect",
         f"udpin:127.0.0.1:{port}", "--speedup", "2", "--ready-after", str(ready_after_s),
         "--ideal"], stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


async def test_that_a_reboot_before_arming_stops_the_engage(tmp_path):
    port = free_port()
    log = open(tmp_path / "mock.out", "w")  # noqa: SIM115 - closed below
    first = _mock(port, 600.0, log)  # never ready: the session keeps streaming, waiting
    second = None
    try:
        link = await connect_with_retry(f"udpout:127.0.0.1:{port}", 60.0, None,
                                        str(tmp_path / "flight.tlog"))
        mission = compile_mission(CIRCLE, CIRCLE["name"])
        flight = asyncio.create_task(fly_mission(link, mission, CommandLevel.ATTITUDE, OFFBOARD,
                                                 tmp_path / "log", handle_signals=False,
                                                 controller=CONTROLLER, vehicle=VEHICLE))
        await asyncio.sleep(4.0)  # preflight done, streaming against the attitude alone
        assert not flight.done()
        stop_process(first, 5.0)  # the autopilot dies ...
        second = _mock(port, 1.0, log)  # ... and boots again, at the same address
        # an error before arming is raised, as every one before arming (the CLI: exit 4)
        with pytest.raises(LinkTimeout) as err:
            await asyncio.wait_for(flight, 60.0)
        stats = link.stats()
        await link.close()
    finally:
        for proc in (first, second):
            if proc is not None:
                stop_process(proc, 5.0)
        log.close()
    assert stats.vehicle_reboots == 1 and stats.repins == 0, (str(err.value), stats)
    assert "the autopilot rebooted during streaming" in str(err.value)
    assert "not engaging" in str(err.value) and "went back from" in stats.last_reboot
    # (streaming comes before the mode change and the arm: nothing was armed)
