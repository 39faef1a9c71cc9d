"""Fixtures of the HIT machinery's tests: the test-only yes/no kind and its template, two
requesters, and local webhook receivers."""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from tests.hits.kinds_for_tests import ensure_registered

TEMPLATES_DIR = Path(__file__).parent / "templates"


@pytest.fixture(autouse=True)
def _yesno_kind(settings):
    """Register the yes/no kind and make its template findable; hash test passwords fast
    (factories create many users)."""
    ensure_registered()
    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
    templates = [dict(t) for t in settings.TEMPLATES]
    templates[0]["DIRS"] = [*templates[0]["DIRS"], TEMPLATES_DIR]
    settings.TEMPLATES = templates


@pytest.fixture
def requester(db):
    from tests.hits.factories import requester_user

    return requester_user("rita")


@pytest.fixture
def other_requester(db):
    from tests.hits.factories import requester_user

    return requester_user("oscar")


class Receiver:
    """A tiny HTTP server on 127.0.0.1 that records every POST and answers 200."""

    def __init__(self) -> None:
        self.requests: list[tuple[dict[str, str], bytes]] = []
        receiver = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers["Content-Length"]))
                receiver.requests.append((dict(self.headers), body))
                self.send_response(200)
                self.send_header("Content-Length", "2")
                self.end_headers()
                self.wfile.write(b"ok")

            def log_message(self, *args: object) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/hook"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    def events(self) -> list[dict]:
        """The JSON bodies received, in order."""
        return [json.loads(body) for _, body in self.requests]

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def webhook_receiver():
    """Start local webhook receivers (``webhook_receiver()`` -> a :class:`Receiver`);
    each is shut down after the test."""
    # Deliveries enqueue the task by name; importing it registers it, so eager mode runs it.
    import crowdplatform.webhooks.tasks  # noqa: F401

    started: list[Receiver] = []

    def start() -> Receiver:
        receiver = Receiver()
        started.append(receiver)
        return receiver

    yield start
    for receiver in started:
        receiver.close()
