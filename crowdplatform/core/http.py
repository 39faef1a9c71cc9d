"""Outbound HTTP that cannot be pointed into the platform's own network.

``url_check`` refuses URLs that are not http(s) or whose host resolves to a non-public
address; ``post`` connects only to public addresses (checked on the connected socket,
after the connection is made and before anything is sent, so DNS rebinding gets
nothing) and ignores ``HTTP(S)_PROXY`` in that mode. With
``WEBHOOK_ALLOW_PRIVATE_HOSTS`` (default on outside production) both allow any host.
"""

from __future__ import annotations

import ipaddress
import socket
from urllib.parse import urlsplit

import requests
import requests.adapters
import urllib3
import urllib3.connection
from django.conf import settings


class UrlRejected(ValueError):
    """A URL the platform will not send to; the message says why."""


class PrivatePeerRefused(Exception):
    """The connection reached a non-public address (raised before anything is sent).

    Not an ``OSError``, so neither urllib3 nor requests wraps or retries it.
    """


def allow_private_hosts() -> bool:
    return bool(settings.WEBHOOK_ALLOW_PRIVATE_HOSTS)


def url_check(url: str, *, field: str = "callback_url") -> None:
    """Refuse URLs the platform must not send to.

    Raises
    ------
    UrlRejected
    """
    parts = urlsplit(url)
    if parts.scheme not in {"http", "https"}:
        raise UrlRejected(f"{field} must be an http or https URL.")
    host = parts.hostname
    if not host:
        raise UrlRejected(f"{field} has no host.")
    if allow_private_hosts():
        return
    try:
        port = parts.port or (443 if parts.scheme == "https" else 80)
        infos = socket.getaddrinfo(host, port, proto=socket.IPPROTO_TCP)
    except (OSError, ValueError) as exc:
        raise UrlRejected(f"{field}'s host does not resolve ({host}).") from exc
    for info in infos:
        address = ipaddress.ip_address(info[4][0].split("%")[0])
        if not address.is_global:
            raise UrlRejected(f"{field} must point to a public host.")


def _peer_check(sock: socket.socket) -> None:
    address = ipaddress.ip_address(sock.getpeername()[0].split("%")[0])
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        address = address.ipv4_mapped
    if not address.is_global:
        raise PrivatePeerRefused(f"the host connected to a private address ({address}).")


class _PublicPeerMixin:
    """Checks the connected address before anything is sent (see the module docstring)."""

    def _new_conn(self) -> socket.socket:
        sock = super()._new_conn()  # type: ignore[misc]
        try:
            _peer_check(sock)
        except PrivatePeerRefused:
            sock.close()
            raise
        return sock


class _PublicHTTPConnection(_PublicPeerMixin, urllib3.connection.HTTPConnection):
    pass


class _PublicHTTPSConnection(_PublicPeerMixin, urllib3.connection.HTTPSConnection):
    pass


class _PublicHTTPPool(urllib3.HTTPConnectionPool):
    ConnectionCls = _PublicHTTPConnection


class _PublicHTTPSPool(urllib3.HTTPSConnectionPool):
    ConnectionCls = _PublicHTTPSConnection


class _PublicOnlyAdapter(requests.adapters.HTTPAdapter):
    """Connects only to public addresses (see the module docstring)."""

    def init_poolmanager(self, *args, **kwargs) -> None:
        super().init_poolmanager(*args, **kwargs)
        self.poolmanager.pool_classes_by_scheme = {
            "http": _PublicHTTPPool,
            "https": _PublicHTTPSPool,
        }


def post(url: str, body: bytes, headers: dict[str, str], *, timeout: float) -> requests.Response:
    """POST once, without redirects; only to public addresses unless private ones are allowed."""
    with requests.Session() as session:
        if not allow_private_hosts():
            session.trust_env = False
            adapter = _PublicOnlyAdapter()
            session.mount("http://", adapter)
            session.mount("https://", adapter)
        return session.post(url, data=body, headers=headers, timeout=timeout, allow_redirects=False)
