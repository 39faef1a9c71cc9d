"""Every page has a rule: public, or a login redirect for anonymous visitors; a worker's
own objects are 404 for other workers. The pages are read from the URL resolver, so a new
page without an entry in ``PAGE_RULES`` fails ``test_every_page_has_a_rule``."""

from __future__ import annotations

import re

import pytest
from django.test import Client
from django.urls import URLPattern, URLResolver, get_resolver

from tests.factories import UserFactory

pytestmark = pytest.mark.django_db

PUBLIC, LOGIN, SIGNED = "public", "login", "signed"

PAGE_RULES: dict[str, str] = {
    "home": PUBLIC,
    "healthz": PUBLIC,
    "signup": PUBLIC,
    "login": PUBLIC,
    "logout": PUBLIC,
    "api-schema": PUBLIC,
    "api-docs": PUBLIC,
    # MTurk frames it without a session; see tests/hits/test_mturk.py for its own rules
    "hits:external": PUBLIC,
    "profile": LOGIN,
    "hits:list": LOGIN,
    "hits:my-work": LOGIN,
    "hits:qualifications": LOGIN,
    "hits:qualification-test": LOGIN,
    "hits:accept-next": LOGIN,
    "hits:task": LOGIN,
    "hits:submit": LOGIN,
    "hits:return": LOGIN,
    "hits:preview": LOGIN,
    "hits:accept": LOGIN,
    "hits:reaccept": LOGIN,
    # supervisors only: 403 for other workers (tests/hits/test_supervision.py)
    "hits:supervise": LOGIN,
    "hits:supervise-item": LOGIN,
    "play": LOGIN,
    "leaderboard": LOGIN,
    # the robot's user's pages: people who own no robot get a refusal page, another
    # person's request is a 404 (tests/robots/learning/test_imitation_pages.py)
    "learning:imitate": LOGIN,
    "learning:imitate-detail": LOGIN,
    "learning:imitate-state": LOGIN,
    "learning:imitate-advance": LOGIN,
    "learning:imitate-choose": LOGIN,
    "learning:imitate-render": LOGIN,
    # anyone holding a signed URL, nobody else (tests/media/test_media_urls.py)
    "media": SIGNED,
}


def _walk(resolver: URLResolver, prefix: str = "", namespace: str = ""):
    for pattern in resolver.url_patterns:
        if isinstance(pattern, URLResolver):
            ns = f"{namespace}{pattern.namespace}:" if pattern.namespace else namespace
            yield from _walk(pattern, prefix + str(pattern.pattern), ns)
        elif isinstance(pattern, URLPattern):
            name = f"{namespace}{pattern.name}" if pattern.name else None
            yield prefix + str(pattern.pattern), name


def pages() -> dict[str, str]:
    """name -> route of every page (the admin and /api/v1/ have their own tests)."""
    out = {}
    for route, name in _walk(get_resolver()):
        if route.startswith(("admin/", "api/v1/", "^api/")):
            continue
        assert name, f"the page {route!r} has no URL name"
        out[name] = route
    return out


def concrete(route: str) -> str:
    return "/" + re.sub(r"<(?:\w+:)?\w+>", "1", route)


def test_every_page_has_a_rule():
    found = pages()
    assert sorted(set(found) - set(PAGE_RULES)) == [], "pages without a rule in PAGE_RULES"
    assert sorted(set(PAGE_RULES) - set(found)) == [], "PAGE_RULES names pages that are gone"


@pytest.mark.parametrize("name", sorted(n for n, rule in PAGE_RULES.items() if rule == LOGIN))
def test_anonymous_visitors_are_sent_to_the_login_page(name):
    path = concrete(pages()[name])
    for method in ("get", "post"):
        response = getattr(Client(), method)(path)
        assert response.status_code == 302, (method, path)
        assert response["Location"] == f"/accounts/login/?next={path}"


@pytest.mark.parametrize(
    "name", sorted(n for n, rule in PAGE_RULES.items() if rule == PUBLIC and n != "logout")
)
def test_public_pages_open_without_a_login(name):
    response = Client().get(concrete(pages()[name]))
    assert response.status_code in (200, 404), name  # 404: page 1 of an object that is not there
    if response.status_code == 302:
        assert "/accounts/login/" not in response["Location"]


@pytest.mark.parametrize("name", sorted(n for n, rule in PAGE_RULES.items() if rule == SIGNED))
def test_signed_pages_refuse_anyone_without_a_signature(name, worker):
    path = concrete(pages()[name])
    signed_in = Client()
    signed_in.force_login(worker)
    for client in (Client(), signed_in):
        assert client.get(path).status_code == 403, path
        assert client.get(path + "?expires=9999999999&signature=x").status_code == 403, path


def test_the_admin_lets_in_staff_only(worker):
    client = Client()
    assert client.get("/admin/")["Location"].startswith("/admin/login/")
    client.force_login(worker)
    for path in ("/admin/", "/admin/hits/campaign/", "/admin/accounts/robotclient/"):
        response = client.get(path)
        assert response.status_code == 302 and response["Location"].startswith("/admin/login/")


@pytest.fixture
def assignment(worker):
    from tests.hits.factories import AssignmentFactory
    from tests.hits.kinds_for_tests import ensure_registered

    ensure_registered()
    return AssignmentFactory(worker=worker)


@pytest.mark.parametrize(
    ("method", "name"), [("get", "task"), ("post", "submit"), ("post", "return")]
)
def test_another_workers_assignment_is_404_and_unchanged(assignment, method, name):
    from hits.models import Assignment

    mallory = UserFactory(username="mallory-pages")
    client = Client()
    client.force_login(mallory)
    url = f"/hits/assignments/{assignment.pk}/" + ("" if name == "task" else f"{name}/")
    response = getattr(client, method)(
        url, {"answer": '{"value": "yes"}'} if method == "post" else {}
    )
    assert response.status_code == 404
    fresh = Assignment.objects.get(pk=assignment.pk)
    assert (fresh.status, fresh.answer) == (Assignment.Status.ACCEPTED, assignment.answer)
