"""Where participants reach the app: the base of a study's join link and QR code, and the warning the admin
pages show when that base is an address only this machine opens.

``TOURPREF_PUBLIC_URL`` (:class:`app.config.Settings`) names it; without it the links use the address the
admin's request came to, which is right when the admin opens the app at the address participants use, and
wrong when the admin opens it at ``localhost`` on the server itself.
"""

from __future__ import annotations

import ipaddress

from fastapi import Request

#: Host names that only this machine reaches: a join link on one of them does not open on a participant's phone.
LOCAL_HOSTS = frozenset({"localhost", "localhost.localdomain", "ip6-localhost"})


def public_base(request: Request) -> str:
    """Where participants reach the app: ``TOURPREF_PUBLIC_URL``, else the address this request came to."""
    return request.app.state.settings.public_url or str(request.base_url).rstrip("/")


def is_local(host: str | None) -> bool:
    """Whether ``host`` (a name or an address) is this machine only: localhost or a loopback address."""
    if not host:
        return False
    name = host.lower().rstrip(".")
    if name in LOCAL_HOSTS or name.endswith(".localhost"):  # every *.localhost name is loopback (RFC 6761)
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def unreachable_warning(request: Request) -> str | None:
    """What the admin pages say when the join links name this machine only (no ``TOURPREF_PUBLIC_URL``, and
    the admin reached the app at localhost or a loopback address), else None."""
    if request.app.state.settings.public_url or not is_local(request.url.hostname):
        return None
    return (
        f"The join links and QR codes point at {public_base(request)}, an address only this computer can open: "
        "participants' phones cannot reach it. Set TOURPREF_PUBLIC_URL to the address they can reach (such as "
        "http://192.0.2.10:8000 on the workshop's network, or the server's public name) and restart, or open "
        "this page at that address."
    )
