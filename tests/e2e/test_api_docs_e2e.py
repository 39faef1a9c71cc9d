"""/api/docs/ (the top bar's "API" link): Swagger UI is served by the site itself, so the
docs work offline and behind firewalls, and nothing is fetched from another host."""

from __future__ import annotations

from urllib.parse import urlparse

import pytest

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]


def test_swagger_ui_renders_the_api_from_local_files_only(page, live_server):
    hosts = set()
    page.on("request", lambda request: hosts.add(urlparse(request.url).netloc))
    page.goto("/api/docs/")
    page.locator("text=/api/v1/me/").first.wait_for(state="visible")
    assert page.is_hidden("#swagger-offline")
    assert hosts == {urlparse(live_server.url).netloc}


def test_when_the_ui_cannot_run_the_page_points_to_the_schema(page):
    page.route("**/swagger-ui-bundle.js", lambda route: route.abort())
    page.goto("/api/docs/")
    page.locator("#swagger-offline").wait_for(state="visible")
    assert page.get_attribute("#swagger-offline a", "href") == "/api/schema/"
    assert page.request.get("/api/schema/").ok
