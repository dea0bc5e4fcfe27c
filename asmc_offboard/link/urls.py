"""The one connection-URL grammar (STYLE 18): which backend a URL goes to, the form that backend
opens, and its parts (scheme, address, serial device and baud rate). `Link.connect`, the
pymavlink transport, the MAVSDK backend and the serial link budget all read URLs through
`parse_url`; the accepted forms are in link/base.py's docstring.

=================================  ==========  =========================================
URL                                backend     parts
=================================  ==========  =========================================
``udpin:HOST:PORT`` (``udp:``)     pymavlink   scheme udpin (udp), address HOST:PORT
``udpout:``, ``udpbcast:``         pymavlink   scheme udpout / udpbcast
``tcp:HOST:PORT``, ``tcpin:``      pymavlink   scheme tcp / tcpin
``/dev/ttyACM0,921600``, ``COM3``  pymavlink   scheme serial, device, baud (default 115200)
``pymavlink+<any of the above>``   pymavlink   explicit
``mavsdk+<MAVSDK URL>``            mavsdk      MAVSDK's scheme; ``serial://DEV:BAUD`` (57600)
``udp://:14540``, ``tcp://H:P``,   pymavlink   MAVSDK forms, translated (`MAVSDK_SCHEMES`)
``serial:///dev/X:BAUD``
=================================  ==========  =========================================
"""

from __future__ import annotations

import re
from dataclasses import dataclass

BACKEND_NAMES = ("pymavlink", "mavsdk")
# URL prefix -> backend name; checked in order, first match wins
URL_PREFIXES: tuple[tuple[str, str], ...] = (
    ("mavsdk+", "mavsdk"),
    ("pymavlink+", "pymavlink"),
    ("udpin:", "pymavlink"),
    ("udpout:", "pymavlink"),
    ("udp:", "pymavlink"),
    ("udpbcast:", "pymavlink"),
    ("tcpin:", "pymavlink"),
    ("tcp:", "pymavlink"),
    ("/dev/", "pymavlink"),
    ("com", "pymavlink"),
)
# the pymavlink schemes other than serial (a URL with none of them is a serial device)
PYMAVLINK_SCHEMES = ("udpin", "udpout", "udpbcast", "udp", "tcpin", "tcp")
# MAVSDK URL scheme -> pymavlink prefix (MAVSDK's udp:// and udpin:// listen, tcp:// connects)
MAVSDK_SCHEMES: dict[str, str] = {"udp": "udpin", "udpin": "udpin", "udpout": "udpout",
                                  "tcp": "tcp", "tcpout": "tcp", "tcpin": "tcpin"}
# schemes MAVSDK's own URLs may be written with a single colon ('udpin:H:P' for 'udpin://H:P')
MAVSDK_SHORT_SCHEMES = ("udpin", "udpout", "tcpin", "tcpout", "tcp", "serial")
DEFAULT_BAUD = {"pymavlink": 115200,  # what the pymavlink transport opens '/dev/ttyX' with
                "mavsdk": 57600}      # MAVSDK's serial:// default
_MAVSDK_URL = re.compile(r"^(?P<scheme>[a-z]+)://(?P<host>[^:/]*):(?P<port>\d+)/?$")
_MAVSDK_SERIAL = re.compile(r"^serial://(?P<device>/?[^:]+)(:(?P<baud>\d+))?$")


@dataclass(frozen=True)
class ConnectionUrl:
    """A connection URL as its backend reads it.

    ``url`` is the form the backend opens (pymavlink's ``udpin:H:P`` / ``/dev/X,BAUD``, or
    MAVSDK's own URL after ``mavsdk+``); ``scheme`` its scheme ("serial" for a serial device;
    "" for a MAVSDK URL without one) and ``rest`` what follows it (HOST:PORT, or the device
    with its baud rate).
    """

    backend: str
    url: str
    scheme: str
    rest: str

    @property
    def is_serial(self) -> bool:
        return self.scheme == "serial"

    @property
    def device(self) -> str | None:
        """The serial device (``/dev/ttyACM0``, ``COM3``); None off serial."""
        return self._serial_parts()[0] if self.is_serial else None

    @property
    def baud(self) -> int | None:
        """The serial baud rate (the backend's default when the URL has none); None off
        serial. ValueError naming the URL when it is not a positive integer."""
        if not self.is_serial:
            return None
        _, text = self._serial_parts()
        if text is None:
            return DEFAULT_BAUD[self.backend]
        try:
            baud = int(text)
        except ValueError:
            raise ValueError(f"serial baud rate must be an integer in {self.url!r}") from None
        if baud <= 0:
            raise ValueError(f"serial baud rate must be positive in {self.url!r}")
        return baud

    def _serial_parts(self) -> tuple[str, str | None]:
        if self.backend == "mavsdk":  # serial:///dev/ttyACM0:57600
            device, sep, baud = self.rest.rpartition(":")
        else:  # /dev/ttyACM0,57600
            device, sep, baud = self.rest.partition(",")
        return (device, baud) if sep else (self.rest, None)

    def mavsdk_form(self) -> str:
        """The URL as MAVSDK's add_any_connection takes it: 'udpin:H:P' -> 'udpin://H:P',
        'tcp://' -> 'tcpout://'; one it has no scheme for as given."""
        if not self.scheme:
            return self.url
        scheme = "tcpout" if self.scheme == "tcp" else self.scheme
        return f"{scheme}://{self.rest}"


def translate_mavsdk_url(url: str) -> str:
    """A MAVSDK-style URL (``udp://:14540``, ``tcp://H:P``, ``serial:///dev/X:BAUD``) in the
    pymavlink form; any other URL unchanged. ValueError for a ``scheme://`` URL with no
    translation, naming the accepted forms."""
    if "://" not in url:
        return url
    m = _MAVSDK_SERIAL.match(url)
    if m:
        return m["device"] + (f",{m['baud']}" if m["baud"] else "")
    m = _MAVSDK_URL.match(url)
    if m and m["scheme"].lower() in MAVSDK_SCHEMES:
        host = m["host"] or "0.0.0.0"
        return f"{MAVSDK_SCHEMES[m['scheme'].lower()]}:{host}:{m['port']}"
    raise ValueError(
        f"unrecognised connection URL {url!r}: no such scheme {url.partition('://')[0]}://; "
        "of the MAVSDK forms udp://:PORT, "
        "udpin://, udpout://, tcp://HOST:PORT, tcpin:// and serial:///dev/X:BAUD are "
        "translated, mavsdk+URL goes to MAVSDK")


def parse_url(url: str, backend: str | None = None) -> ConnectionUrl:
    """A connection URL -> its backend and parts.

    ``backend`` forces a backend (then the URL is taken as that backend's, minus a
    ``<backend>+`` prefix). ValueError for a URL no backend claims, listing the accepted forms.
    """
    if not isinstance(url, str) or not url.strip():
        raise ValueError(f"connection URL must be a non-empty string, got {url!r}")
    url = url.strip()
    if backend is not None:
        if backend not in BACKEND_NAMES:
            raise ValueError(f"unknown link backend {backend!r}; choose from "
                             f"{sorted(BACKEND_NAMES)}")
        return _parts(backend, url.removeprefix(backend + "+"))
    if not url.lower().startswith(("mavsdk+", "pymavlink+")):
        url = translate_mavsdk_url(url)
    lowered = url.lower()
    for prefix, name in URL_PREFIXES:
        if lowered.startswith(prefix):
            return _parts(name, url[len(prefix):] if prefix.endswith("+") else url)
    raise ValueError(
        f"unrecognised connection URL {url!r}; expected one of udpin:HOST:PORT, "
        "udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, /dev/ttyXXX[,BAUD], "
        "or mavsdk+<mavsdk url> (e.g. mavsdk+udpin://0.0.0.0:14540)"
    )


def _parts(backend: str, url: str) -> ConnectionUrl:
    lowered = url.lower()
    if backend == "mavsdk":
        scheme, sep, rest = url.partition("://")
        if sep:
            return ConnectionUrl(backend, url, scheme.lower(), rest)
        for short in MAVSDK_SHORT_SCHEMES:
            if lowered.startswith(short + ":"):
                return ConnectionUrl(backend, url, short, url[len(short) + 1:])
        return ConnectionUrl(backend, url, "", url)
    for scheme in PYMAVLINK_SCHEMES:
        if lowered.startswith(scheme + ":"):
            return ConnectionUrl(backend, url, scheme, url[len(scheme) + 1:])
    return ConnectionUrl(backend, url, "serial", url)


def resolve_url(url: str, backend: str | None = None) -> tuple[str, str]:
    """Connection URL -> (backend name, the URL that backend understands); see `parse_url`."""
    parsed = parse_url(url, backend)
    return parsed.backend, parsed.url
