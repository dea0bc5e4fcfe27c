"""The one URL grammar (link/base.py): MAVSDK-style URLs translated to the pymavlink form."""

from __future__ import annotations

import pytest

from asmc_offboard.link.base import LinkUnavailable, check_serial_device, resolve_url


@pytest.mark.parametrize("url, expected", [
    ("udp://:14540", ("pymavlink", "udpin:0.0.0.0:14540")),
    ("udpin://0.0.0.0:14540", ("pymavlink", "udpin:0.0.0.0:14540")),
    ("udpout://10.0.0.2:14550", ("pymavlink", "udpout:10.0.0.2:14550")),
    ("tcp://127.0.0.1:5760", ("pymavlink", "tcp:127.0.0.1:5760")),
    ("tcpout://127.0.0.1:5760", ("pymavlink", "tcp:127.0.0.1:5760")),
    ("tcpin://0.0.0.0:5760", ("pymavlink", "tcpin:0.0.0.0:5760")),
    ("serial:///dev/ttyACM0:57600", ("pymavlink", "/dev/ttyACM0,57600")),
    ("serial:///dev/ttyUSB1", ("pymavlink", "/dev/ttyUSB1")),
    ("udpin:127.0.0.1:14540", ("pymavlink", "udpin:127.0.0.1:14540")),
    ("mavsdk+udpin://0.0.0.0:14540", ("mavsdk", "udpin://0.0.0.0:14540")),
])
def test_that_each_url_form_resolves_to_its_backend_and_pymavlink_form(url, expected):
    assert resolve_url(url) == expected


@pytest.mark.parametrize("url", ["http://x:80", "udp://host", "ftp://:21"])
def test_that_an_untranslatable_scheme_is_refused_with_the_accepted_forms(url):
    with pytest.raises(ValueError, match="udp://:PORT"):
        resolve_url(url)


def test_that_a_missing_serial_device_is_unavailable_and_a_present_one_passes():
    with pytest.raises(LinkUnavailable, match="/dev/ttyACM-absent does not exist"):
        check_serial_device("/dev/ttyACM-absent,57600")
    check_serial_device("/dev/null,57600")
    check_serial_device("udpin:0.0.0.0:14540")
