"""`asmc-offboard signing`: make a key, install it on an autopilot, or turn signing off.

* ``signing new-key FILE`` writes a random 32-byte key as 64 hex characters, mode 0600.
* ``signing setup --connect URL --key FILE`` sends SETUP_SIGNING over a link you trust (USB, or
  ArduPilot SITL's first port, tcp:127.0.0.1:5760, which ArduPilot always accepts unsigned),
  then switches this link to signing and confirms both directions: a HEARTBEAT from the
  autopilot that verifies with the key, and a signed parameter read that it answers.
* ``signing disable --connect URL`` sends the all-zero key, which turns ArduPilot's signing off.

ArduPilot supports MAVLink 2 signing; PX4 v1.16 does not (setup then fails with that reason).
The key never leaves this computer except inside SETUP_SIGNING; logs show only its id.
"""

from __future__ import annotations

import argparse
import asyncio
import time
from pathlib import Path

from asmc_offboard.errors import AsmcError, SigningRequired
from asmc_offboard.link.base import Link
from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.link.signing import (
    SigningConfig,
    load_timestamp,
    start_timestamp,
    write_new_key,
)

SETUP_SENDS = 3  # SETUP_SIGNING has no ack: send it a few times, spaced out
CONFIRM_TIMEOUT_S = 5.0
# a parameter every firmware of the kind has (ArduPilot 4.7 renamed SYSID_THISMAV): the signed
# read of it confirms the autopilot accepts what this link signs
CONFIRM_PARAM = {AutopilotKind.ARDUPILOT: "MOT_THST_HOVER", AutopilotKind.PX4: "MPC_THR_HOVER"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("signing", help="MAVLink 2 signing keys: create, install, disable",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True
    new = actions.add_parser("new-key", help="write a random key file (mode 0600)")
    new.add_argument("file", type=Path)
    new.set_defaults(func=run_new_key)
    setup = actions.add_parser("setup", help="install a key on the autopilot and confirm it")
    setup.add_argument("--connect", required=True, metavar="URL",
                       help="a link you trust (USB; ArduPilot SITL: tcp:127.0.0.1:5760)")
    setup.add_argument("--key", required=True, type=Path, metavar="FILE")
    setup.add_argument("--autopilot", choices=[k.value for k in AutopilotKind], default=None)
    setup.add_argument("--connect-timeout", type=float, default=15.0)
    setup.set_defaults(func=run_setup)
    off = actions.add_parser("disable", help="turn the autopilot's signing off (all-zero key)")
    off.add_argument("--connect", required=True, metavar="URL")
    off.add_argument("--autopilot", choices=[k.value for k in AutopilotKind], default=None)
    off.add_argument("--connect-timeout", type=float, default=15.0)
    off.set_defaults(func=run_disable)


def run_new_key(args: argparse.Namespace) -> int:
    key = write_new_key(args.file)
    print(f"wrote a new signing key to {args.file} (id {SigningConfig(key).fingerprint}, "
          "mode 0600)")
    return 0


async def _connect(args: argparse.Namespace) -> Link:
    expected = AutopilotKind.parse(args.autopilot) if args.autopilot else None
    link = await Link.connect(args.connect, timeout_s=args.connect_timeout, autopilot=expected)
    if not link.supports_signing_setup:
        await link.close()
        raise SigningRequired(f"{args.connect}: this backend cannot sign; use a pymavlink URL")
    if link.is_armed():
        await link.close()
        raise AsmcError("the vehicle is armed: autopilots refuse SETUP_SIGNING while armed")
    return link


async def _send_setup(link: Link, key: bytes, initial_timestamp: int) -> None:
    for _ in range(SETUP_SENDS):
        link.send_setup_signing(key, initial_timestamp)
        await asyncio.sleep(0.1)


async def _setup(args: argparse.Namespace) -> int:
    cfg = SigningConfig.from_key_file(args.key)
    link = await _connect(args)
    try:
        initial = start_timestamp(load_timestamp(cfg.timestamp_file), time.time())
        await _send_setup(link, cfg.key, initial)
        link.start_signing(cfg)  # type: ignore[attr-defined]
        started = time.monotonic()
        deadline = started + CONFIRM_TIMEOUT_S
        while link.verified_messages() == 0 or \
                link.heartbeat_age_s() > time.monotonic() - started:  # type: ignore[attr-defined]
            if time.monotonic() > deadline:
                why = (" (PX4 v1.16 has no MAVLink signing)"
                       if link.autopilot is AutopilotKind.PX4 else "")
                raise SigningRequired(
                    f"the autopilot did not start signing within {CONFIRM_TIMEOUT_S:g} s after "
                    f"SETUP_SIGNING{why}; nothing verified with key {cfg.fingerprint}")
            await asyncio.sleep(0.1)
        value = await link.get_param(CONFIRM_PARAM[link.autopilot])
        print(f"signing key {cfg.fingerprint} installed on {link.autopilot.value} system "
              f"{link.target_system}: {link.verified_messages()} signed messages verified "
              f"and a signed parameter read answered ({CONFIRM_PARAM[link.autopilot]} = {value:g})")
    finally:
        await link.close()
    return 0


async def _disable(args: argparse.Namespace) -> int:
    link = await _connect(args)
    try:
        await _send_setup(link, bytes(32), 0)
    finally:
        await link.close()
    print(f"sent the all-zero key to {args.connect}: signing is off on ArduPilot "
          "(a link that kept a key now sees unsigned traffic)")
    return 0


def run_setup(args: argparse.Namespace) -> int:
    return asyncio.run(_setup(args))


def run_disable(args: argparse.Namespace) -> int:
    return asyncio.run(_disable(args))

