"""Every endpoint has a permission rule, and the rule holds.

The API operations are read from the OpenAPI schema and the pages from the URL resolver,
so a new endpoint without an entry in ``API_RULES`` / ``PAGE_RULES`` fails
``test_every_*_has_a_rule`` until someone decides who may call it (and then the
parametrised tests below check that decision against the running code).

API rules
    ``any``             any authenticated caller (robot token or signed-in person)
    ``robot``           robot clients only (token); a browser session gets 403
    ``robot_or_staff``  robot clients and staff; a non-staff person gets 403
    ``worker``          people signed in with a session; a robot token gets 403
Unauthenticated calls are always a JSON 401 (``WWW-Authenticate: Token``). Objects owned
by a robot client (or a player) are 404 for every other one, whatever the method, and
nothing changes.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import pytest
from django.test import Client
from django.urls import URLPattern, URLResolver, get_resolver
from drf_spectacular.generators import SchemaGenerator
from rest_framework.permissions import AllowAny, IsAuthenticated
from rest_framework.test import APIClient

from crowdplatform.accounts.permissions import IsRobotClient, IsRobotClientOrStaff, IsWorker
from tests.factories import UserFactory

pytestmark = pytest.mark.django_db

ANY, ROBOT, ROBOT_OR_STAFF, WORKER = "any", "robot", "robot_or_staff", "worker"

API_RULES: dict[tuple[str, str], str] = {
    ("GET", "/api/v1/me/"): ANY,
    # label system (tilegame.api)
    ("GET", "/api/v1/images/"): ROBOT,
    ("POST", "/api/v1/images/"): ROBOT,
    ("GET", "/api/v1/images/{id}/"): ROBOT,
    ("GET", "/api/v1/label-requests/"): ROBOT,
    ("POST", "/api/v1/label-requests/"): ROBOT,
    ("GET", "/api/v1/label-requests/{id}/"): ROBOT,
    ("DELETE", "/api/v1/label-requests/{id}/"): ROBOT,
    ("GET", "/api/v1/attribute-groups/"): ROBOT,
    ("POST", "/api/v1/attribute-groups/"): ROBOT,
    ("GET", "/api/v1/attribute-groups/{id}/"): ROBOT,
    ("GET", "/api/v1/attribute-groups/{id}/labels/"): ROBOT,
    ("POST", "/api/v1/attribute-groups/{id}/labels/"): ROBOT,
    # campaigns (hits.api)
    ("GET", "/api/v1/campaigns/"): ROBOT,
    ("POST", "/api/v1/campaigns/"): ROBOT,
    ("GET", "/api/v1/campaigns/{id}/"): ROBOT,
    ("POST", "/api/v1/campaigns/{id}/publish/"): ROBOT,
    ("POST", "/api/v1/campaigns/{id}/pause/"): ROBOT,
    ("POST", "/api/v1/campaigns/{id}/finish/"): ROBOT,
    ("GET", "/api/v1/campaigns/{id}/results/"): ROBOT,
    ("POST", "/api/v1/campaigns/grading/"): ROBOT,
    ("GET", "/api/v1/campaigns/{id}/consensus/"): ROBOT,
    ("GET", "/api/v1/pipelines/"): ROBOT,
    ("POST", "/api/v1/pipelines/"): ROBOT,
    ("GET", "/api/v1/pipelines/{id}/"): ROBOT,
    # the game (tilegame.api)
    ("GET", "/api/v1/game/sessions/"): WORKER,
    ("POST", "/api/v1/game/sessions/"): WORKER,
    ("GET", "/api/v1/game/sessions/{id}/"): WORKER,
    ("POST", "/api/v1/game/sessions/{id}/moves/"): WORKER,
    ("GET", "/api/v1/game/leaderboard/"): WORKER,
    ("GET", "/api/v1/game/player/"): WORKER,
    # imitation (robots.api): shared goal models, no per-client objects
    ("POST", "/api/v1/imitation/infer/"): ROBOT_OR_STAFF,
    ("POST", "/api/v1/imitation/candidates/"): ROBOT_OR_STAFF,
    ("POST", "/api/v1/imitation/train/"): ROBOT_OR_STAFF,
    ("GET", "/api/v1/imitation/models/"): ROBOT_OR_STAFF,
    ("GET", "/api/v1/imitation/models/{version}/"): ROBOT_OR_STAFF,
    # robot jobs (robots.jobs.api)
    ("GET", "/api/v1/robot-jobs/"): ROBOT,
    ("GET", "/api/v1/robot-jobs/{id}/"): ROBOT,
    ("POST", "/api/v1/robot-jobs/claim/"): ROBOT,
    ("POST", "/api/v1/robot-jobs/{id}/progress/"): ROBOT,
    ("POST", "/api/v1/robot-jobs/{id}/outcome/"): ROBOT,
}

# Permission classes an API view may use (AllowAny, or none at all, is never right here).
KNOWN_PERMISSIONS = {IsAuthenticated, IsRobotClient, IsRobotClientOrStaff, IsWorker}

# Bodies for the calls that check a caller *is* let in: invalid on purpose, so nothing
# is created (a 400 shows the caller got past the permission check).
PROBE_BODY: dict[tuple[str, str], dict[str, Any]] = {
    ("POST", "/api/v1/imitation/train/"): {"campaign_ids": []},
}


@pytest.fixture(autouse=True)
def _fast_passwords(settings):
    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]


def schema_operations() -> list[tuple[str, str]]:
    schema = SchemaGenerator().get_schema(request=None, public=True)
    ops = []
    for path, item in schema["paths"].items():
        for method in item:
            if method in {"get", "post", "put", "patch", "delete"}:
                ops.append((method.upper(), path))
    return sorted(ops)


def concrete(path: str, value: object = 1) -> str:
    return re.sub(r"\{[^}]+\}", str(value), path)


def call(client: APIClient | Client, method: str, path: str, body: dict | None = None):
    kwargs: dict[str, Any] = {}
    if method in {"POST", "PUT", "PATCH"}:
        kwargs = {"data": body or {}, "format": "json"} if isinstance(client, APIClient) else {}
    return getattr(client, method.lower())(path, **kwargs)


def session_client(user) -> APIClient:
    client = APIClient()
    client.force_login(user)
    return client


# --- every endpoint has a rule -------------------------------------------------------------


def test_every_api_operation_in_the_schema_has_a_rule():
    ops = schema_operations()
    missing = [op for op in ops if op not in API_RULES]
    stale = [op for op in API_RULES if op not in ops]
    assert not missing, f"API operations without a permission rule in API_RULES: {missing}"
    assert not stale, f"API_RULES names operations the schema no longer has: {stale}"


def _walk(resolver: URLResolver, prefix: str = ""):
    for pattern in resolver.url_patterns:
        if isinstance(pattern, URLResolver):
            yield from _walk(pattern, prefix + str(pattern.pattern))
        elif isinstance(pattern, URLPattern):
            yield prefix + str(pattern.pattern), pattern


def _view_class(pattern: URLPattern):
    callback = pattern.callback
    return getattr(callback, "cls", None) or getattr(callback, "view_class", None)


def test_every_api_view_declares_a_known_permission_rule():
    """Also the views the schema might not show: none is open to anonymous callers."""
    seen = 0
    for route, pattern in _walk(get_resolver()):
        if not route.startswith("api/v1/"):
            continue
        view = _view_class(pattern)
        assert view is not None, f"{route} is not a DRF view"
        classes = set(getattr(view, "permission_classes", []))
        assert classes, f"{route} has no permission classes"
        assert AllowAny not in classes, f"{route} allows anonymous callers"
        assert classes <= KNOWN_PERMISSIONS, f"{route}: unknown permission rule {classes}"
        seen += 1
    assert seen >= len({path for _, path in API_RULES})


# --- the rules hold --------------------------------------------------------------------------


@pytest.mark.parametrize(("method", "path"), sorted(API_RULES))
def test_unauthenticated_callers_get_a_json_401(anon_client, method, path):
    response = call(anon_client, method, concrete(path))
    assert response.status_code == 401, (method, path, response.content)
    assert response["Content-Type"] == "application/json"
    assert response["WWW-Authenticate"] == "Token"
    assert "detail" in response.json()


@pytest.mark.parametrize(("method", "path"), sorted(API_RULES))
def test_a_bad_token_gets_a_json_401_even_with_a_session(worker, method, path):
    client = session_client(worker)
    client.credentials(HTTP_AUTHORIZATION="Token not-a-real-token")
    response = call(client, method, concrete(path))
    assert response.status_code == 401
    assert response.json() == {"detail": "Invalid or revoked token."}


@pytest.mark.parametrize(
    ("method", "path"), sorted(op for op, rule in API_RULES.items() if rule == ROBOT)
)
def test_robot_only_endpoints_refuse_people_signed_in(worker, method, path):
    staff = UserFactory(username="stella", is_staff=True, is_superuser=True)
    for user in (worker, staff):
        response = call(session_client(user), method, concrete(path))
        assert response.status_code == 403, (user, method, path)
        assert "robot clients" in response.json()["detail"]


@pytest.mark.parametrize(
    ("method", "path"), sorted(op for op, rule in API_RULES.items() if rule == ROBOT_OR_STAFF)
)
def test_robot_or_staff_endpoints_refuse_other_people(worker, method, path):
    response = call(session_client(worker), method, concrete(path))
    assert response.status_code == 403
    assert "robot clients and staff" in response.json()["detail"]


@pytest.mark.parametrize(
    ("method", "path"), sorted(op for op, rule in API_RULES.items() if rule == WORKER)
)
def test_worker_only_endpoints_refuse_robot_tokens(robot_api, method, path):
    response = call(robot_api, method, concrete(path))
    assert response.status_code == 403
    assert "not robot tokens" in response.json()["detail"]


@pytest.mark.parametrize(("method", "path"), sorted(API_RULES))
def test_the_callers_a_rule_admits_get_past_it(robot, robot_api, worker, method, path):
    robot[0].verified = True  # some writes need a verified client (tested in tilegame)
    robot[0].save(update_fields=["verified"])
    rule = API_RULES[(method, path)]
    callers = {
        ANY: [robot_api, session_client(worker)],
        ROBOT: [robot_api],
        ROBOT_OR_STAFF: [robot_api, session_client(UserFactory(username="sam", is_staff=True))],
        WORKER: [session_client(worker)],
    }[rule]
    for client in callers:
        response = call(client, method, concrete(path, 999999), PROBE_BODY.get((method, path)))
        assert response.status_code not in (401, 403), (method, path, response.content)


@pytest.mark.parametrize(
    ("method", "path"),
    sorted(op for op in API_RULES if op[0] in {"POST", "PUT", "PATCH", "DELETE"}),
)
def test_session_writes_need_the_csrf_token(method, path):
    """A browser session never writes without CSRF (token callers need none)."""
    staff = UserFactory(username="stella", is_staff=True)
    client = APIClient(enforce_csrf_checks=True)
    client.force_login(staff)
    response = call(client, method, concrete(path))
    assert response.status_code == 403
    assert "CSRF" in response.json()["detail"]


# --- others' objects are 404, and nothing changes -------------------------------------------


def _campaign(robot_api) -> Callable[[], Any]:
    from hits.models import Campaign
    from tests.hits.kinds_for_tests import ensure_registered

    ensure_registered()
    body = {
        "kind": "yesno",
        "title": "Cup?",
        "reward": "0.05",
        "assignments_per_hit": 1,
        "assignment_duration_seconds": 600,
        "lifetime_seconds": 86400,
        "auto_approval_delay_seconds": 3600,
        "payloads": [{"question": "Cup?"}],
        "publish": True,
    }
    response = robot_api.post("/api/v1/campaigns/", body, format="json")
    assert response.status_code == 201, response.content
    pk = response.json()["id"]
    return pk, lambda: Campaign.objects.filter(pk=pk).values("status", "title").get()


def _label_request(robot) -> tuple[int, Callable[[], Any]]:
    from crowdplatform.labels.models import Label
    from tests.labels.factories import label_request

    label = label_request(robot[0])
    return label.pk, lambda: Label.objects.filter(pk=label.pk).values("status").get()


def _image(robot) -> tuple[int, Callable[[], Any]]:
    from tests.labels.factories import stored_image

    image = stored_image(robot[0])
    return image.pk, lambda: None


def _own_group(robot) -> tuple[int, Callable[[], Any]]:
    from crowdplatform.labels import services
    from crowdplatform.labels.models import Label

    client = robot[0]
    client.verified = True
    client.save(update_fields=["verified"])
    group = services.attribute_group_create(
        owner=client, name="robot-a-secret", attributes=["left", "right"]
    )
    return group.pk, lambda: Label.objects.filter(group=group).count()


def _robot_job(robot) -> tuple[int, Callable[[], Any]]:
    from robots.jobs.models import RobotJob
    from robots.jobs.services import job_claim, job_create

    made, _ = job_create(client=robot[0], kind="build_model", key="perm", payload={"n": 1})
    job_claim(client=robot[0], claim_id="perm-claim")
    return made.pk, lambda: RobotJob.objects.filter(pk=made.pk).values().get()


def _pipeline(robot) -> tuple[int, Callable[[], Any]]:
    from hits.models import Pipeline
    from hits.services.pipelines import pipeline_create
    from tests.labels.factories import stored_image

    made = pipeline_create(owner_client=robot[0], image_ids=[stored_image(robot[0]).pk])
    return made.pk, lambda: Pipeline.objects.filter(pk=made.pk).values().get()


def _game_session(worker_client, robot) -> tuple[int, Callable[[], Any]]:
    from tests.tilegame.game_factories import Player, playable_group
    from tilegame.models import GameSession

    playable_group(robot[0], per_attribute=2, requests=1)
    player = Player.start(worker_client)
    return (
        player.id,
        lambda: (
            GameSession.objects.filter(pk=player.id).values("actions_verified", "refusals").get()
        ),
    )


# path -> (who owns it: "robot" or "worker", builder name)
OWNED: dict[str, str] = {
    "/api/v1/images/{id}/": "image",
    "/api/v1/label-requests/{id}/": "label_request",
    "/api/v1/attribute-groups/{id}/": "own_group",
    "/api/v1/attribute-groups/{id}/labels/": "own_group",
    "/api/v1/campaigns/{id}/": "campaign",
    "/api/v1/campaigns/{id}/publish/": "campaign",
    "/api/v1/campaigns/{id}/pause/": "campaign",
    "/api/v1/campaigns/{id}/finish/": "campaign",
    "/api/v1/campaigns/{id}/results/": "campaign",
    "/api/v1/campaigns/{id}/consensus/": "campaign",
    "/api/v1/pipelines/{id}/": "pipeline",
    "/api/v1/game/sessions/{id}/": "game_session",
    "/api/v1/game/sessions/{id}/moves/": "game_session",
    "/api/v1/robot-jobs/{id}/": "robot_job",
    "/api/v1/robot-jobs/{id}/progress/": "robot_job",
    "/api/v1/robot-jobs/{id}/outcome/": "robot_job",
}
WELL_FORMED: dict[str, dict[str, Any]] = {
    "/api/v1/game/sessions/{id}/moves/": {
        "seed": 1,
        "start": 0,
        "actions": [],
        "digest": "0" * 64,
    },
    "/api/v1/robot-jobs/{id}/progress/": {"progress": {"placed": 1}},
    "/api/v1/robot-jobs/{id}/outcome/": {"status": "done", "outcome": {}},
}
# Detail paths with no owner: goal models are shared by every robot client.
SHARED = {"/api/v1/imitation/models/{version}/"}


def test_every_detail_path_is_owned_or_declared_shared():
    detail = {path for _, path in API_RULES if "{" in path}
    assert detail == set(OWNED) | SHARED


@pytest.fixture
def media(settings, tmp_path):
    settings.MEDIA_ROOT = tmp_path / "media"
    settings.TILEGAME_IMAGES_PER_ATTRIBUTE = 2


@pytest.mark.parametrize(("method", "path"), sorted(op for op in API_RULES if op[1] in OWNED))
def test_someone_elses_object_is_404_and_stays_unchanged(
    media, robot, robot_api, other_robot_api, worker_client, stranger, method, path
):
    builder = OWNED[path]
    if builder == "campaign":
        pk, snapshot = _campaign(robot_api)
    elif builder == "game_session":
        pk, snapshot = _game_session(worker_client, robot)
    else:
        pk, snapshot = {
            "image": _image,
            "label_request": _label_request,
            "own_group": _own_group,
            "robot_job": _robot_job,
            "pipeline": _pipeline,
        }[builder](robot)
    owner_api = worker_client if builder == "game_session" else robot_api
    outsider = session_client(stranger) if builder == "game_session" else other_robot_api
    before = snapshot()

    body = WELL_FORMED.get(path, {})  # a malformed body is a 400 before any lookup
    response = call(outsider, method, concrete(path, pk), body)
    assert response.status_code == 404, (method, path, response.content)
    assert response["Content-Type"] == "application/json"
    assert snapshot() == before

    # the owner does reach it (so the 404 above is about ownership, not a missing row)
    if method == "GET":
        assert call(owner_api, method, concrete(path, pk)).status_code == 200


# --- lists and filters show only the caller's own objects ------------------------------------

LISTS = {
    "/api/v1/images/": "image",
    "/api/v1/label-requests/": "label_request",
    "/api/v1/attribute-groups/": "own_group",
    "/api/v1/campaigns/": "campaign",
    "/api/v1/robot-jobs/": "robot_job",
    "/api/v1/pipelines/": "pipeline",
}


def test_every_robot_list_is_checked_for_leaks():
    lists = {path for (method, path), rule in API_RULES.items() if method == "GET"}
    lists = {p for p in lists if "{" not in p and API_RULES[("GET", p)] == ROBOT}
    assert lists == set(LISTS)


def test_another_clients_lists_and_filters_show_none_of_robot_as_objects(
    media, robot, robot_api, other_robot_api, worker_client, stranger
):
    own = {
        "image": _image(robot)[0],
        "label_request": _label_request(robot)[0],
        "own_group": _own_group(robot)[0],
        "campaign": _campaign(robot_api)[0],
        "robot_job": _robot_job(robot)[0],
        "pipeline": _pipeline(robot)[0],
    }
    for path, kind in LISTS.items():
        mine = {row["id"] for row in robot_api.get(path).json()["results"]}
        theirs = {row["id"] for row in other_robot_api.get(path).json()["results"]}
        assert own[kind] in mine and own[kind] not in theirs, path
    # filtering by robot-a's own group is an unknown group for robot-b
    group = own["own_group"]
    response = other_robot_api.get(f"/api/v1/label-requests/?attribute_group={group}")
    assert response.status_code == 400 and "robot-a-secret" not in response.content.decode()
    assert robot_api.get(f"/api/v1/label-requests/?attribute_group={group}").status_code == 200
    # and a player's sessions are listed for that player only
    session_id, _ = _game_session(worker_client, robot)
    assert [s["id"] for s in worker_client.get("/api/v1/game/sessions/").json()["results"]] == [
        session_id
    ]
    assert session_client(stranger).get("/api/v1/game/sessions/").json()["results"] == []
