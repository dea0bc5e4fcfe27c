"""What a flight shows while it flies and records when it ends: the live status line's security
part and the link's counters for meta.json."""

from __future__ import annotations

import dataclasses
import sys

from asmc_offboard.link.base import Link, LinkStats


def count_or_na(n: int) -> str:
    return str(n) if n >= 0 else "n/a"


def security_status(st: LinkStats) -> str:
    """The status line's security part: shown when signing is on or something was dropped."""
    if not (st.signed or st.rx_rejected > 0 or st.rx_spoofed > 0 or st.rx_implausible > 0):
        return ""
    return (f" {'signed' if st.signed else 'unsigned'} rej={count_or_na(st.rx_rejected)}"
            f" spoof={count_or_na(st.rx_spoofed)} implaus={st.rx_implausible}")


def link_record(link: Link) -> dict[str, object]:
    """The link's counters and security state for meta.json (never the key itself)."""
    rec: dict[str, object] = dict(dataclasses.asdict(link.stats()))
    signing = link.signing
    rec["signing_key_id"] = signing.fingerprint if signing is not None else None
    return rec  # pinned_address: LinkStats's (UDP: host and port; tcpin: the host alone)


def status_to_stderr(line: str) -> None:
    sys.stderr.write("\r" + line + " ")
    sys.stderr.flush()
