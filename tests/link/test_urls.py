"""The one URL grammar (link/urls.py): every accepted form, MAVSDK-style URLs translated to the
pymavlink form, and the parts the backends, the transport and the budget read."""

from __future__ import annotations

import pytest

from asmc_offboard.link.base import LinkUnavailable, check_serial_device, resolve_url
from asmc_offboard.link.urls import parse_url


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


@pytest.mark.parametrize("url, backend, scheme, device, baud", [
    ("udpin:0.0.0.0:14540", "pymavlink", "udpin", None, None),
    ("udp://:14540", "pymavlink", "udpin", None, None),
    ("udpbcast:192.168.1.255:14550", "pymavlink", "udpbcast", None, None),
    ("tcp:127.0.0.1:5760", "pymavlink", "tcp", None, None),
    ("/dev/ttyACM0,921600", "pymavlink", "serial", "/dev/ttyACM0", 921600),
    ("/dev/ttyUSB0", "pymavlink", "serial", "/dev/ttyUSB0", 115200),  # the transport's default
    ("serial:///dev/ttyACM0:57600", "pymavlink", "serial", "/dev/ttyACM0", 57600),
    ("COM3", "pymavlink", "serial", "COM3", 115200),
    ("mavsdk+serial:///dev/ttyACM0", "mavsdk", "serial", "/dev/ttyACM0", 57600),  # MAVSDK's
    ("mavsdk+udpin://0.0.0.0:14540", "mavsdk", "udpin", None, None),
])
def test_that_one_parser_gives_each_url_its_backend_scheme_device_and_baud(url, backend, scheme,
                                                                          device, baud):
    parsed = parse_url(url)
    assert (parsed.backend, parsed.scheme, parsed.device, parsed.baud) == (backend, scheme,
                                                                           device, baud)


@pytest.mark.parametrize("inner, mavsdk", [
    ("udpin://0.0.0.0:14540", "udpin://0.0.0.0:14540"),
    ("udpin:0.0.0.0:14540", "udpin://0.0.0.0:14540"),
    ("tcp://127.0.0.1:5760", "tcpout://127.0.0.1:5760"),
    ("tcp:127.0.0.1:5760", "tcpout://127.0.0.1:5760"),
    ("serial:///dev/ttyACM0:921600", "serial:///dev/ttyACM0:921600"),
    ("udp://:14540", "udp://:14540"),
])
def test_that_a_mavsdk_url_reaches_mavsdk_in_its_own_form(inner, mavsdk):
    assert parse_url(inner, "mavsdk").mavsdk_form() == mavsdk


def test_that_the_link_backend_table_and_the_grammar_name_the_same_backends():
    from asmc_offboard.link.base import BACKENDS
    from asmc_offboard.link.urls import BACKEND_NAMES

    assert set(BACKENDS) == set(BACKEND_NAMES)


@pytest.mark.parametrize("url", ["/dev/ttyUSB0,fast", "/dev/ttyUSB0,-9600"])
def test_that_the_transport_refuses_a_bad_baud_rate_before_opening_anything(url):
    from asmc_offboard.link.pymavlink_transport import open_transport

    with pytest.raises(ValueError, match="baud rate must be"):
        open_transport(url, 0.1)
