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
