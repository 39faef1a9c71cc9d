"""The home page and the base layout every page extends."""

import pytest

pytestmark = pytest.mark.django_db


def test_home_page_lists_what_people_can_do(anon_client):
    page = anon_client.get("/").content.decode()
    for label in ("HITs", "Play", "Leaderboard", "For robots"):
        assert f"<h2>{label}</h2>" in page
    assert "every match of an unknown tile labels" in page
