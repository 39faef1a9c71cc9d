"""What every page shares: the admin's branded header, error pages in the site's layout."""

from __future__ import annotations

import pytest
from django.test import Client

from tests.factories import UserFactory

pytestmark = pytest.mark.django_db


@pytest.fixture
def staff_client() -> Client:
    client = Client()
    client.force_login(UserFactory(username="desk", is_staff=True, is_superuser=True))
    return client


def test_admin_header_is_branded_and_links_the_site_once(staff_client):
    page = staff_client.get("/admin/").content.decode()
    assert "crowdplatform — requester workplace" in page
    assert page.count("View site") == 1
    assert '<a href="/">View site</a>' in page


def test_missing_page_is_a_404_in_the_site_layout(client):
    worker = UserFactory(username="lost")
    client.force_login(worker)
    response = client.get("/hits/987654/")
    page = response.content.decode()
    assert response.status_code == 404
    assert 'class="topbar"' in page and "Page not found" in page
    assert 'action="/accounts/logout/"' in page  # still signed in, still has the navigation


def test_refused_page_is_a_403_in_the_site_layout(client):
    client.force_login(UserFactory(username="temp", is_staff=True))  # staff, but no rights
    response = client.get("/admin/hits/campaign/add/")
    assert response.status_code == 403
    assert 'class="topbar"' in response.content.decode()


def test_expired_form_says_so_in_the_site_layout():
    client = Client(enforce_csrf_checks=True)
    client.force_login(UserFactory(username="slow"))
    response = client.post("/accounts/profile/", {"display_name": "x"})
    page = response.content.decode()
    assert response.status_code == 403
    assert "This form has expired" in page and 'class="topbar"' in page


def test_server_error_page_needs_no_request_context():
    from django.template.loader import get_template

    page = get_template("500.html").render()
    assert "Something went wrong" in page and 'class="topbar"' in page
