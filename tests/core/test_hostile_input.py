"""Hostile input gets a small, clean 400, never a 500 (issue 9, defects 3 and 4).

The requests are generated from the OpenAPI schema (drf-spectacular's generator), not
listed by hand: every operation with a JSON body gets a body nested 2,000 levels deep and
bodies whose every string holds a NUL or a lone surrogate; every string query parameter
gets a NUL. A new endpoint is covered the day it appears in the schema.
"""

from __future__ import annotations

import json
import re
from typing import Any
from urllib.parse import urlencode

import pytest
from drf_spectacular.generators import SchemaGenerator
from hypothesis import given, settings
from hypothesis import strategies as st
from rest_framework.test import APIClient

from crowdplatform.core import parsers as our_parsers
from crowdplatform.core.parsers import MAX_JSON_DEPTH, json_depth
from crowdplatform.core.text import (
    UnsafeText,
    check_text,
    find_unsafe_form,
    find_unsafe_text,
    text_problem,
)
from tests.labels.factories import game_session, platform_group

NUL = "a\u0000b"
SURROGATE = "a\ud800b"
DEEP = 2_000

SCHEMA = SchemaGenerator().get_schema(request=None, public=True)


def _operations(
    predicate,
) -> list[tuple[str, str, dict[str, Any]]]:
    return [
        (method.upper(), path, op)
        for path, ops in SCHEMA["paths"].items()
        for method, op in ops.items()
        if predicate(op)
    ]


def _json_schema(op: dict[str, Any]) -> dict[str, Any] | None:
    return op.get("requestBody", {}).get("content", {}).get("application/json", {}).get("schema")


JSON_OPERATIONS = _operations(lambda op: _json_schema(op) is not None)
FORM_OPERATIONS = _operations(
    lambda op: "application/x-www-form-urlencoded" in op.get("requestBody", {}).get("content", {})
)
STRING_QUERY_OPERATIONS = [
    (method, path, param["name"])
    for method, path, op in _operations(lambda op: True)
    for param in op.get("parameters", [])
    if param["in"] == "query" and param.get("schema", {}).get("type") == "string"
]


def _resolve(schema: dict[str, Any]) -> dict[str, Any]:
    while "$ref" in schema:
        schema = SCHEMA["components"]["schemas"][schema["$ref"].rsplit("/", 1)[1]]
    for combined in ("allOf", "oneOf", "anyOf"):
        if combined in schema:
            return _resolve(schema[combined][0])
    return schema


def sample(schema: dict[str, Any], text: str) -> Any:
    """A value of ``schema`` whose every string is ``text`` (free-form objects get one
    string property, so the text sits one level further down)."""
    schema = _resolve(schema)
    kind = schema.get("type")
    if kind == "object" or "properties" in schema:
        properties = schema.get("properties") or {}
        if not properties:
            return {"title": text}
        return {name: sample(sub, text) for name, sub in properties.items()}
    if kind == "array":
        return [sample(schema.get("items", {}), text)]
    if kind in ("integer", "number"):
        return 1
    if kind == "boolean":
        return True
    return text  # strings, and values of any type


def strings_in(value: Any, path: str = "") -> dict[str, str]:
    """Every string of ``value`` by its path (``payloads[0].title``)."""
    if isinstance(value, dict):
        out: dict[str, str] = {}
        for key, item in value.items():
            out.update(strings_in(item, f"{path}.{key}" if path else key))
        return out
    if isinstance(value, list):
        out = {}
        for i, item in enumerate(value):
            out.update(strings_in(item, f"{path}[{i}]"))
        return out
    return {path: value} if isinstance(value, str) else {}


@pytest.fixture
def world(db, settings, robot, worker):
    """A verified robot with its own group, a player with a session: every operation's
    path resolves, so each body is read."""
    from crowdplatform.labels import services

    settings.PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
    robot[0].verified = True
    robot[0].save(update_fields=["verified"])
    group = platform_group("stiffness")
    own = services.attribute_group_create(owner=robot[0], name="grasp", attributes=["a", "b"])
    session = game_session(group, worker)
    robot_api = APIClient()
    robot_api.credentials(HTTP_AUTHORIZATION=f"Token {robot[1]}")
    player_api = APIClient()
    player_api.force_login(worker)
    from robots.jobs.services import job_create

    job, _ = job_create(client=robot[0], kind="generic", payload={"step": 1})
    ids = {
        "/api/v1/attribute-groups/": own.pk,
        "/api/v1/game/sessions/": session.pk,
        "/api/v1/robot-jobs/": job.pk,
    }
    return {"robot": robot_api, "player": player_api, "ids": ids}


def _call(world, method: str, path: str, body: str | bytes, content_type: str):
    for prefix, pk in world["ids"].items():
        if path.startswith(prefix):
            path = path.replace("{id}", str(pk))
    assert "{" not in path, f"no object for the path parameter of {path}"
    client = world["player"] if path.startswith("/api/v1/game/") else world["robot"]
    return client.generic(method, path, body, content_type=content_type)


def test_the_schema_has_the_operations_the_issue_names():
    paths = {path for _, path, _ in JSON_OPERATIONS}
    for reported in ("/api/v1/label-requests/", "/api/v1/campaigns/", "/api/v1/imitation/train/"):
        assert reported in paths
    assert "/api/v1/game/sessions/{id}/moves/" in paths
    assert {name for *_, name in STRING_QUERY_OPERATIONS} >= {"attribute_group", "group"}


def test_a_body_nested_2000_levels_is_a_400_naming_the_limit(world):
    body = '{"a": ' * DEEP + "1" + "}" * DEEP
    for method, path, _ in JSON_OPERATIONS:
        response = _call(world, method, path, body, "application/json")
        assert response.status_code == 400, (method, path, response.content)
        assert f"at most {MAX_JSON_DEPTH} levels" in response.json()["detail"]


@pytest.mark.parametrize("text", [NUL, SURROGATE], ids=["nul", "lone-surrogate"])
def test_a_nul_or_lone_surrogate_in_any_string_is_a_400_naming_its_path(world, text):
    from crowdplatform.labels.models import AttributeGroup, Label

    before = (Label.objects.count(), AttributeGroup.objects.count())
    for method, path, op in JSON_OPERATIONS:
        body = sample(_json_schema(op), text)
        if not strings_in(body):  # no text field: the check is the edge's, not a serializer's
            body["comment"] = text
        strings = strings_in(body)
        # ensure_ascii (the default) writes a surrogate as the \ud800 escape a client sends
        response = _call(world, method, path, json.dumps(body), "application/json")
        assert response.status_code == 400, (method, path, response.content)
        [(field, messages)] = response.json().items()
        assert field in strings, f"{method} {path}: {field!r} is not a path of {sorted(strings)}"
        assert ("NUL" if text == NUL else "lone surrogate") in messages[0]
    assert (Label.objects.count(), AttributeGroup.objects.count()) == before


def test_a_nul_in_a_form_field_is_a_400_naming_it(world):
    """Every operation whose view also reads HTML forms (the schema declares JSON only for
    them, crowdplatform.core.schema): a form field with a NUL is refused like JSON text."""
    tried = 0
    for method, path, op in FORM_OPERATIONS + JSON_OPERATIONS:
        content = op["requestBody"]["content"]
        schema = (content.get("application/x-www-form-urlencoded") or content["application/json"])[
            "schema"
        ]
        properties = _resolve(schema).get("properties") or {}
        strings = [n for n, sub in properties.items() if _resolve(sub).get("type") == "string"]
        if not strings:
            continue
        body = urlencode(dict.fromkeys(strings, NUL))
        response = _call(world, method, path, body, "application/x-www-form-urlencoded")
        if response.status_code == 415:  # this view reads JSON only
            continue
        tried += 1
        assert response.status_code == 400, (method, path, response.content)
        [(field, messages)] = response.json().items()
        assert field in strings and "NUL" in messages[0]
    assert tried


def test_a_nul_in_a_string_query_parameter_is_a_400_naming_it(world):
    for method, path, name in STRING_QUERY_OPERATIONS:
        query = urlencode({name: NUL})
        response = _call(world, method, f"{path}?{query}", "", "application/json")
        assert response.status_code == 400, (method, path, name, response.content)
        assert response.json() == {name: [text_problem(NUL)]}


def test_a_multipart_upload_with_a_nul_in_a_field_is_a_400(robot_api, db):
    from tests.labels.factories import upload_file

    form = {"attribute_group": NUL, "bbox": "0,0,4,4", "image": upload_file()}
    response = robot_api.post("/api/v1/label-requests/", form, format="multipart")
    assert response.status_code == 400
    assert response.json() == {"attribute_group": [text_problem(NUL)]}


def test_every_api_view_parses_bodies_with_the_checked_parsers():
    """A view setting ``parser_classes`` itself would skip the checks: none does with
    DRF's own JSON, form or multipart parser."""
    from rest_framework import parsers as drf

    generator = SchemaGenerator()
    generator._initialise_endpoints()
    checked = (our_parsers.JSONParser, our_parsers.FormParser, our_parsers.MultiPartParser)
    seen = 0
    for path, _, method, view in generator.endpoints:
        for parser in getattr(view.cls, "parser_classes", []):
            seen += 1
            if issubclass(parser, drf.JSONParser | drf.FormParser | drf.MultiPartParser):
                assert issubclass(parser, checked), f"{method} {path} uses {parser}"
    assert seen


@pytest.mark.slow
def test_a_million_unknown_keys_get_a_short_400(robot_api, db):
    """Each unknown key used to get its own message: a 142 MB response. Now at most a few
    names and a count; the body stays within the 12 MiB JSON limit."""
    keys = [f"{n:x}" for n in range(1_000_000)]
    body = "{" + ",".join(f'"{k}":0' for k in keys) + "}"
    response = robot_api.generic(
        "POST", "/api/v1/label-requests/", body, content_type="application/json"
    )
    assert response.status_code == 400
    assert len(response.content) < 10_000
    errors = response.json()
    named = [k for k, v in errors.items() if v[0].startswith("Unknown field")]
    assert 1 <= len(named) <= 5 and set(named) <= set(keys)
    count = re.search(r"(\d+) unknown fields", errors["non_field_errors"][-1])
    assert count is not None and int(count.group(1)) == len(keys)


def test_a_few_unknown_keys_are_each_named(robot_api, db):
    body = {"attribute_group": "x", "bbox": [0, 0, 1, 1], "zz1": 1, "zz2": 2}
    errors = robot_api.post("/api/v1/label-requests/", body, format="json").json()
    assert errors["zz1"][0].startswith("Unknown field; this endpoint takes ")
    assert "zz2" in errors and "non_field_errors" not in errors


def test_a_huge_unknown_key_is_cut_in_the_message(robot_api, db):
    name = "k" * 100_000
    response = robot_api.post("/api/v1/label-requests/", {name: 1}, format="json")
    assert response.status_code == 400 and len(response.content) < 10_000


# --- pages: forms and query strings -------------------------------------------------------


def test_a_nul_in_the_log_in_form_is_a_400_not_a_500(client, db):
    response = client.post("/accounts/login/", {"username": NUL, "password": "x"})
    assert response.status_code == 400
    assert b"username" in response.content


def test_a_nul_in_a_page_query_string_is_a_400(client, db):
    response = client.get("/accounts/login/", {"next": NUL})
    assert response.status_code == 400


def test_a_hit_answer_with_an_escaped_nul_is_refused_by_the_kind():
    from hits.kinds import KindValidationError
    from hits.views import parse_answer

    with pytest.raises(KindValidationError) as refused:
        parse_answer(json.dumps({"cells": [1] * 81, "title": NUL}))
    assert "answer.title" in str(refused.value.errors["answer"])
    with pytest.raises(KindValidationError):
        parse_answer("[" * DEEP + "]" * DEEP)


def test_the_build_kind_refuses_unsafe_text_in_names():
    from hits.kinds import KindValidationError
    from hits.kinds.build import clean_text

    for text in (NUL, SURROGATE):
        with pytest.raises(KindValidationError) as refused:
            clean_text(text, field="title", max_length=80, required=False, what="title")
        assert "title" in refused.value.errors
    assert clean_text("  a  b ", field="t", max_length=80, required=True, what="t") == "a b"


def test_an_upload_file_with_unsafe_text_or_deep_nesting_is_refused():
    from hits.uploads import UploadError, parse_upload

    good = json.dumps([{"class_name": "house"}]).encode()
    assert parse_upload(name="a.json", data=good)[0].payload == {"class_name": "house"}
    unsafe = json.dumps([{"class_name": "house"}, {"class_name": SURROGATE}]).encode()
    with pytest.raises(UploadError, match=r"row 2: payload\.class_name"):
        parse_upload(name="a.json", data=unsafe)
    with pytest.raises(UploadError, match="nested"):
        parse_upload(name="a.json", data=b"[" * DEEP + b"]" * DEEP)


# --- the pieces, against obviously correct references --------------------------------------


def _depth_reference(value: Any) -> int:
    if isinstance(value, dict):
        return 1 + max((_depth_reference(v) for v in value.values()), default=0)
    if isinstance(value, list):
        return 1 + max((_depth_reference(v) for v in value), default=0)
    return 0


_tricky_text = st.text(alphabet=st.sampled_from('ab"\\[]{}\u00e9\n'), max_size=6)
_json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | _tricky_text,
    lambda children: (
        st.lists(children, max_size=3) | st.dictionaries(_tricky_text, children, max_size=3)
    ),
    max_leaves=30,
)


@settings(max_examples=300, deadline=None)
@given(_json_values, st.booleans())
def test_json_depth_matches_the_decoded_depth(value, indent):
    text = json.dumps(value, indent=1 if indent else None, ensure_ascii=False)
    assert json_depth(text) == _depth_reference(value)


def test_json_depth_never_underestimates_and_needs_no_recursion():
    text = "[" * 200_000 + "]" * 200_000
    assert json_depth(text) == 200_000
    assert json_depth(text, at_least=10**6) >= 200_000  # not scanned: an upper bound


def _first_unsafe_reference(value: Any, path: str = "") -> str | None:
    if isinstance(value, str):
        return path if ("\x00" in value or any(0xD800 <= ord(c) <= 0xDFFF for c in value)) else None
    if isinstance(value, dict):
        for key, item in value.items():
            here = f"{path}.{key}" if path else key
            if "\x00" in key or any(0xD800 <= ord(c) <= 0xDFFF for c in key):
                return here
            found = _first_unsafe_reference(item, here)
            if found is not None:
                return found
    if isinstance(value, list):
        for i, item in enumerate(value):
            found = _first_unsafe_reference(item, f"{path}[{i}]")
            if found is not None:
                return found
    return None


_names = st.text(alphabet="abc", min_size=1, max_size=3)
_maybe_unsafe = st.text(
    alphabet=st.sampled_from(["a", "é", "\x00", "\ud800", "\udfff"]), max_size=3
)
_unsafe_values = st.recursive(
    st.integers() | _maybe_unsafe,
    lambda children: st.lists(children, max_size=3) | st.dictionaries(_names, children, max_size=3),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None)
@given(_unsafe_values)
def test_find_unsafe_text_finds_the_first_unsafe_string_in_document_order(value):
    found = find_unsafe_text(value)
    expected = _first_unsafe_reference(value)
    if expected is None:
        assert found is None
    else:
        assert found is not None and found.field == (expected or "non_field_errors")


def test_deep_values_are_walked_without_recursion():
    value: Any = NUL
    for _ in range(20_000):  # twenty times Python's recursion limit
        value = [value]
    found = find_unsafe_text(value)
    assert found is not None and found.field == "[0]" * 20_000


def test_a_paired_surrogate_escape_is_fine_and_a_lone_one_is_not():
    assert json.loads('"\\ud83d\\ude00"') == "\U0001f600"
    assert text_problem(json.loads('"\\ud83d\\ude00"')) is None
    assert "U+DE00" in (text_problem(json.loads('"\\ude00\\ud83d"')) or "")
    with pytest.raises(UnsafeText) as refused:
        check_text(NUL, field="title")
    assert refused.value.field == "title"


def test_unsafe_field_names_are_shown_escaped():
    found = find_unsafe_form([("ti\x00tle", ["x"])])
    assert found is not None and found.field == "ti\\u0000tle"
    found = find_unsafe_text({"payloads": [{"\ud800": 1}]})
    assert found is not None and found.field == "payloads[0].\\ud800"
    assert found.problem.startswith("field name ")
