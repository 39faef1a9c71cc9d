"""Schemathesis fuzzes every operation of the OpenAPI schema in-process, with the checks of
``schemathesis run --checks all``: no input makes the API answer 500, every status code,
content type, header and body it answers is the one the schema declares, schema-valid
requests are not refused for their shape, and schema-invalid ones are refused.

Bounded: a few positive and a few negative examples per operation, derandomized (the same
examples every run), about half a minute in all."""

from __future__ import annotations

import pytest

schemathesis = pytest.importorskip("schemathesis")

from django.test import Client  # noqa: E402
from hypothesis import HealthCheck, Phase, settings  # noqa: E402
from schemathesis import checks as st_checks  # noqa: E402
from schemathesis.generation import GenerationMode  # noqa: E402

from tests.tilegame.game_factories import playable_group  # noqa: E402

pytestmark = pytest.mark.django_db

#: ``--checks all`` less the checks that need a second request with other credentials
#: or a stateful run (links between operations): ignored_auth is covered by
#: test_endpoint_permissions (every endpoint refuses strangers), use_after_free and
#: ensure_resource_availability need links this schema does not declare.
CHECKS = [
    st_checks.not_a_server_error,
    st_checks.status_code_conformance,
    st_checks.content_type_conformance,
    st_checks.response_schema_conformance,
    st_checks.response_headers_conformance,
    st_checks.negative_data_rejection,
    st_checks.positive_data_acceptance,
    st_checks.missing_required_header,
    st_checks.unsupported_method,
]

#: Operations whose schema-valid requests may rightly be refused, and why: the validity
#: depends on the database or on content no JSON schema describes. Every other check
#: still runs on them, and positive_data_acceptance on every other operation.
REFUSED_FOR_CONTENT = {
    "POST /api/v1/images/": "the file must be a PNG, JPEG or WebP image, not any bytes",
    "POST /api/v1/label-requests/": "exactly one of image/image_id, the box inside the image",
    "POST /api/v1/attribute-groups/{id}/labels/": "the same, and an attribute of the group",
    "GET /api/v1/label-requests/": "attribute_group must name a group that exists",
    "POST /api/v1/campaigns/": "each payload is checked by its kind (hits/kinds)",
    "POST /api/v1/attribute-groups/": "accept_confidence's range (a pattern cannot state it)",
    "POST /api/v1/imitation/candidates/": "class_name must be a class of the goal model",
    "POST /api/v1/imitation/infer/": "the same",
    "POST /api/v1/imitation/train/": "the demonstrations must come from recorded sessions",
    "POST /api/v1/robot-jobs/claim/": "kinds must name job kinds that exist",
    "POST /api/v1/campaigns/grading/": "each item is checked by the grade kind",
    "POST /api/v1/pipelines/": "image_ids must be images of the caller; stage configs by kind",
}


def _schema():
    from crowdplatform.wsgi import application

    loaded = schemathesis.openapi.from_wsgi("/api/schema/?format=json", application)
    # Unknown query parameters are ignored, as HTTP APIs do (cache busters, tracking
    # tags): not counted as schema-violating requests. Unknown body fields are refused.
    loaded.config.generation.update(
        modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE],
        allow_x00=True,
        allow_extra_parameters=False,
    )
    return loaded


schema = _schema()


CSRF = "qa" * 16  # any 32 alphanumerics: the cookie and the header only have to agree


@pytest.fixture
def _keep_test_connection():
    """Schemathesis calls the WSGI application directly, and Django closes the database
    connection at the start and end of each request; inside a test that connection holds
    the test's transaction (PostgreSQL), so, like Django's test client, keep it open."""
    from django.core.signals import request_finished, request_started
    from django.db import close_old_connections

    request_started.disconnect(close_old_connections)
    request_finished.disconnect(close_old_connections)
    yield
    request_started.connect(close_old_connections)
    request_finished.connect(close_old_connections)


@pytest.fixture
def fuzz_world(settings, tmp_path, robot, worker, _keep_test_connection):
    settings.MEDIA_ROOT = tmp_path / "media"
    settings.TILEGAME_IMAGES_PER_ATTRIBUTE = 2
    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
    robot[0].verified = True
    robot[0].save(update_fields=["verified"])
    playable_group(robot[0], per_attribute=2, requests=1)
    browser = Client()
    browser.force_login(worker)
    session = browser.cookies["sessionid"].value
    return {
        "robot": {"Authorization": f"Token {robot[1]}"},
        "worker": {"X-CSRFToken": CSRF},
        "worker_cookies": {"sessionid": session, "csrftoken": CSRF},
    }


@schema.parametrize()
@settings(
    max_examples=4,
    deadline=None,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: a failure is shown as found
    suppress_health_check=list(HealthCheck),
    derandomize=True,
)
def test_the_api_answers_what_its_schema_says(case, fuzz_world):
    """Game operations as a signed-in player (session + CSRF), the rest as a robot."""
    caller = "worker" if case.path.startswith("/api/v1/game/") else "robot"
    if caller == "worker":
        case.cookies = {**(case.cookies or {}), **fuzz_world["worker_cookies"]}
    checks = CHECKS
    if f"{case.method.upper()} {case.path}" in REFUSED_FOR_CONTENT:
        checks = [c for c in CHECKS if c is not st_checks.positive_data_acceptance]
    case.call_and_validate(headers=fuzz_world[caller], checks=checks)
