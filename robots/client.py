"""PURE of Django: the Python SDK robot clients use to talk to crowdplatform over HTTP."""

from __future__ import annotations

from typing import Any

import requests


class CrowdPlatformError(Exception):
    """The platform answered with an error status."""

    def __init__(self, status: int, payload: Any) -> None:
        super().__init__(f"HTTP {status}: {payload}")
        self.status = status
        self.payload = payload


class Client:
    """A thin client: ``Client(base_url, token).me()``.

    Later issues add methods for label requests, campaigns and imitation.
    """

    def __init__(self, base_url: str, token: str, *, timeout: float = 10.0) -> None:
        self.base_url = base_url.rstrip("/")
        self.session = requests.Session()
        self.session.headers["Authorization"] = f"Token {token}"
        self.timeout = timeout

    def request(self, method: str, path: str, **kwargs: Any) -> Any:
        response = self.session.request(
            method, f"{self.base_url}{path}", timeout=self.timeout, **kwargs
        )
        payload: Any = response.json() if response.content else None
        if response.status_code >= 400:
            raise CrowdPlatformError(response.status_code, payload)
        return payload

    def me(self) -> dict[str, Any]:
        result: dict[str, Any] = self.request("GET", "/api/v1/me/")
        return result
