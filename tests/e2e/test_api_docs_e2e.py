"""/api/docs/ (the top bar's "API" link) loads Swagger UI from a CDN; when the browser cannot
reach it the page says so and points to the schema instead of staying blank."""

from __future__ import annotations

import pytest

pytestmark = [pytest.mark.e2e, pytest.mark.django_db(transaction=True)]

CDN = "https://cdn.jsdelivr.net/**"


def test_without_the_cdn_the_docs_page_points_to_the_schema(page):
    page.route(CDN, lambda route: route.abort())
    page.goto("/api/docs/")
    note = page.locator("#swagger-offline")
    note.wait_for(state="visible")
    assert page.get_attribute("#swagger-offline a[href='/api/schema/']", "href") == "/api/schema/"
    assert page.request.get("/api/schema/").ok


def test_with_the_cdn_the_note_stays_hidden(page):
    fake_bundle = (
        "window.SwaggerUIBundle = function () { return {}; };"
        "SwaggerUIBundle.presets = {apis: {}}; SwaggerUIBundle.plugins = {DownloadUrl: {}};"
    )

    def serve(route):
        if route.request.url.endswith(".js"):
            body = (
                fake_bundle
                if "bundle" in route.request.url
                else "window.SwaggerUIStandalonePreset = {};"
            )
            route.fulfill(status=200, content_type="application/javascript", body=body)
        else:
            route.fulfill(status=200, content_type="text/css", body="")

    page.route(CDN, serve)
    page.goto("/api/docs/")
    page.wait_for_load_state("load")
    assert page.is_hidden("#swagger-offline")
