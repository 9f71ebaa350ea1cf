"""The live view's options: where it listens (``[HOST:]PORT``) and how fast it serves (Hz).

Checked before anything starts — by the live-view node, ``tirebench launch
--live`` and ``tirebench replay --live`` alike — without loading the Foxglove SDK
(:mod:`tirebench_bringup.live_server` does).  The host defaults to 127.0.0.1
(loopback: only this machine's viewers); port 0 lets the system pick one.
"""

from __future__ import annotations

import ipaddress
import re

DEFAULT_HOST = "127.0.0.1"
DEFAULT_BACKLOG = (
    1024  # messages queued per viewer before its oldest is dropped (the SDK's default)
)
_HOSTNAME = re.compile(
    r"[A-Za-z0-9]([A-Za-z0-9-]*[A-Za-z0-9])?(\.[A-Za-z0-9]([A-Za-z0-9-]*[A-Za-z0-9])?)*"
)


class LiveViewError(ValueError):
    """A bad live-view option (address, rate, backlog)."""


def parse_address(text: str) -> tuple[str, int]:
    """``PORT`` or ``HOST:PORT`` → (host, port); host 127.0.0.1 when left out.

    Raises:
        LiveViewError: not that form, or the port is not 0–65535.
    """
    host, sep, port_text = str(text).strip().rpartition(":")
    if not sep:
        host = DEFAULT_HOST
    host = host.strip("[]") or DEFAULT_HOST
    try:
        ipaddress.ip_address(host)
    except ValueError:
        if not _HOSTNAME.fullmatch(host):
            raise LiveViewError(
                f"live view address {text!r}: {host!r} is neither an IP address nor a host "
                "name (IPv6 goes in brackets: [::1]:8765)"
            ) from None
    try:
        port = int(port_text)
    except ValueError:
        raise LiveViewError(
            f"live view address {text!r}: expected [HOST:]PORT, e.g. 8765 or "
            "127.0.0.1:8765 (PORT 0 = any free port)"
        ) from None
    if not 0 <= port <= 65535:
        raise LiveViewError(f"live view port {port} is not in 0..65535")
    return host, port


def check_rate(rate: float) -> float:
    """The decimation rate [Hz]: 0 (full rate) or a positive number."""
    try:
        value = float(rate)
    except (TypeError, ValueError):
        raise LiveViewError(
            f"live view rate {rate!r} must be a number of Hz (0 = full rate)"
        ) from None
    if not value >= 0 or value == float("inf"):
        raise LiveViewError(f"live view rate {rate!r} must be >= 0 Hz (0 = full rate)")
    return value
