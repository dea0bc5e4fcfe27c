"""What `Link` declares about signing and pinning (STYLE 16): every backend defines it, MAVSDK
with fixed values, and the checks on it read the declaration, not an attribute that may be
missing."""

import pytest
from fakes import FakeLink

from asmc_offboard.cli.fly_cmd import check_signing
from asmc_offboard.errors import SigningRequired
from asmc_offboard.link.base import Link
from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.link.shared import address_text

DECLARED = ("signing", "vehicle_signs", "supports_signing_setup", "send_setup_signing")


def test_that_link_declares_signing_state_as_abstract():
    assert set(DECLARED) <= Link.__abstractmethods__


@pytest.mark.parametrize("module", ["pymavlink_backend", "mavsdk_backend"])
def test_that_each_backend_defines_the_whole_interface(module):
    import importlib

    mod = importlib.import_module(f"asmc_offboard.link.{module}")
    cls = mod.PymavlinkLink if module == "pymavlink_backend" else mod.MavsdkLink
    assert cls.__abstractmethods__ == frozenset()


def test_that_the_mavsdk_backend_says_it_cannot_sign():
    from asmc_offboard.link.mavsdk_backend import MavsdkLink

    link = MavsdkLink.__new__(MavsdkLink)  # the declared values need no connection
    link.url = "udpin://0.0.0.0:14540"
    link._tlog = None
    assert link.signing is None and link.vehicle_signs is False
    assert link.supports_signing_setup is False
    with pytest.raises(SigningRequired, match="MAVSDK backend cannot sign"):
        link.send_setup_signing(bytes(32), 0)
    assert link._backend_counters()["pinned_address"] is None


@pytest.mark.parametrize(("addr", "text"), [
    (("192.168.1.7", 14580), "192.168.1.7:14580"),  # UDP: host and port
    ("10.0.0.2", "10.0.0.2"),  # tcpin: the host
    (None, None),
])
def test_that_a_pinned_address_reads_as_text(addr, text):
    assert address_text(addr) == text


def test_that_an_unsigned_link_to_a_signing_vehicle_is_refused():
    link = FakeLink(AutopilotKind.ARDUPILOT)
    check_signing(link, None)  # the vehicle does not sign: nothing to refuse
    link.vehicle_signs = True
    with pytest.raises(SigningRequired, match="signs its MAVLink messages"):
        check_signing(link, None)
