"""Production mode shows no debug information: DEBUG off, no browsable API, plain 404 and
500 pages, JSON errors under /api/, webhooks to public hosts only."""

from __future__ import annotations

import json

import pytest
from django.test import Client, override_settings
from django.urls import path

from crowdplatform import urls as root_urls
from tests.core.test_settings import run_django

pytestmark = pytest.mark.django_db

PRODUCTION = {
    "DJANGO_ENV": "production",
    "DJANGO_SECRET_KEY": "test-" + "k9Xw2Lq7Zr" * 6,
    "DJANGO_ALLOWED_HOSTS": "crowd.example.org",
}
PROBE = """
import json
from django.conf import settings
from crowdplatform.core.http import allow_private_hosts
print(json.dumps({
    "debug": settings.DEBUG,
    "renderers": settings.REST_FRAMEWORK["DEFAULT_RENDERER_CLASSES"],
    "private_webhooks": allow_private_hosts(),
    "secure_cookies": [settings.SESSION_COOKIE_SECURE, settings.CSRF_COOKIE_SECURE],
}))
"""


def test_production_settings_hide_debugging_aids():
    result = run_django(PRODUCTION, "shell", "-c", PROBE)
    assert result.returncode == 0, result.stderr
    seen = json.loads(result.stdout.strip().splitlines()[-1])
    assert seen["debug"] is False
    assert seen["renderers"] == ["rest_framework.renderers.JSONRenderer"]
    assert seen["private_webhooks"] is False
    assert seen["secure_cookies"] == [True, True]


def _crash(request):
    raise RuntimeError("secret internal detail")


urlpatterns = [path("crash/", _crash), path("api/v1/crash/", _crash), *root_urls.urlpatterns]


@override_settings(ROOT_URLCONF=__name__, DEBUG=False)
def test_with_debug_off_errors_show_no_internals():
    browser = Client(raise_request_exception=False)
    missing = browser.get("/no-such-page/")
    assert missing.status_code == 404
    assert b"URLconf" not in missing.content and b"crash/" not in missing.content
    crashed = browser.get("/crash/")
    assert crashed.status_code == 500
    assert b"Something went wrong" in crashed.content
    assert b"secret internal detail" not in crashed.content and b"Traceback" not in crashed.content
    api = browser.get("/api/v1/crash/")
    assert api.status_code == 500 and api.json() == {"detail": "Internal server error."}
