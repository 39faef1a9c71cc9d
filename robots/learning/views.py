"""The robot's user's pages: seed 000's scenario (§V-A) in the browser.

* ``/imitate/`` -- the user's requests and a new one: build a model on the 9 x 9 grid and
  label it (step 1); posting it makes the robot post its build campaign (step 2);
* ``/imitate/<id>/`` -- where the request stands (a progress list of the seven steps),
  the three candidates drawn side by side, the user's pick, the built model's render;
* ``/imitate/<id>/state/`` (GET) and ``/imitate/<id>/advance/`` (POST, moves the request
  on first) -- the same as JSON, for the page's polling and for scripted users;
* ``/imitate/<id>/choose/`` (POST ``score``) -- the pick (step 6 -> 7);
* ``/imitate/<id>/render.png`` -- the render of the built model.

Only a signed-in person who owns an active robot client may use them; anyone else
signed in gets a page saying so (403). Another person's request is a 404, whatever the
method, and nothing changes.
"""

from __future__ import annotations

import json
from typing import Any

from django.contrib import messages
from django.contrib.auth.decorators import login_required
from django.http import FileResponse, Http404, HttpRequest, HttpResponse, JsonResponse
from django.shortcuts import redirect, render
from django.urls import reverse
from django.views.decorators.http import require_GET, require_http_methods, require_POST

from crowdplatform.core.errors import ApplicationError, InvalidInput
from crowdplatform.core.parsers import MAX_JSON_DEPTH, json_depth
from crowdplatform.media.models import Image, ImageUpload
from robots.imitation.vocabulary import CLASSES
from robots.jobs.models import RobotJob
from robots.learning import imitation_requests, selectors
from robots.learning.imitation_requests import (
    MAX_DEMOS_PER_CLASS,
    MAX_DISTRACTORS,
    MAX_PRACTICE_BUILDS,
    MAX_RATERS,
)
from robots.learning.models import ImitationRequest

COLOURS = ("red", "yellow", "green", "blue")


def _refusal(request: HttpRequest) -> HttpResponse:
    return render(request, "learning/no_robot.html", status=403)


def _own_request(request: HttpRequest, pk: int) -> ImitationRequest:
    found = selectors.imitation_request_of(request.user, pk)
    if found is None:
        raise Http404("No such imitation request.")
    return found


def _int(value: Any, default: int, field: str) -> int:
    if value in (None, ""):
        return default
    try:
        return int(str(value).strip())
    except ValueError:
        raise InvalidInput("A whole number.", field=field) from None


def _grid_from(raw: str | None) -> Any:
    if not raw:
        raise InvalidInput("Place at least one block on the grid.", field="grid")
    if json_depth(raw, at_least=MAX_JSON_DEPTH) > MAX_JSON_DEPTH:
        raise InvalidInput("Not a grid.", field="grid")
    try:
        return json.loads(raw)
    except ValueError:
        raise InvalidInput("Not a grid.", field="grid") from None


def _defaults() -> dict[str, Any]:
    return {
        "demos_per_class": 10,
        "distractors": MAX_DISTRACTORS,
        "raters_per_hit": 3,
        "practice_builds": 0,
        "builder": ImitationRequest.Builder.PLATFORM,
    }


@login_required
@require_http_methods(["GET", "POST"])
def imitate(request: HttpRequest) -> HttpResponse:
    robots = list(selectors.robots_of(request.user))
    if not robots:
        return _refusal(request)
    form: dict[str, Any] = {"class_name": "", "part_names": ["", "", "", ""], **_defaults()}
    errors: dict[str, str] = {}
    if request.method == "POST":
        post = request.POST
        form.update(
            class_name=post.get("class_name", ""),
            part_names=[post.get(f"part_{c}", "") for c in COLOURS],
            grid=post.get("grid", ""),
            robot=post.get("robot", ""),
        )
        try:
            client = next((r for r in robots if str(r.pk) == post.get("robot", "")), None)
            if client is None and len(robots) == 1 and not post.get("robot"):
                client = robots[0]
            if client is None:
                raise InvalidInput("Choose one of your robots.", field="robot")
            numbers = {
                name: _int(post.get(name), default, name)
                for name, default in _defaults().items()
                if name != "builder"
            }
            form.update(numbers, builder=post.get("builder", ImitationRequest.Builder.PLATFORM))
            created = imitation_requests.imitation_request_create(
                owner=request.user,
                client=client,
                grid=_grid_from(post.get("grid")),
                class_name=form["class_name"],
                part_names=form["part_names"],
                builder=form["builder"],
                **numbers,
            )
        except InvalidInput as exc:
            errors[exc.field or "form"] = str(exc.detail)
        else:
            messages.success(
                request,
                f"{created.client.name} posted a build campaign for “{created.class_name}”.",
            )
            return redirect("learning:imitate-detail", pk=created.pk)
    return render(
        request,
        "learning/imitate.html",
        {
            "robots": robots,
            "form": form,
            "errors": errors,
            "requests": selectors.imitation_requests_of(request.user)[:20],
            "colours": COLOURS,
            "known_classes": CLASSES,
            "limits": {
                "demos_per_class": MAX_DEMOS_PER_CLASS,
                "distractors": MAX_DISTRACTORS,
                "raters_per_hit": MAX_RATERS,
                "practice_builds": MAX_PRACTICE_BUILDS,
            },
        },
        status=400 if errors else 200,
    )


def _named_parts(names: list[str]) -> list[dict[str, Any]]:
    return [
        {"code": i + 1, "colour": colour, "name": name}
        for i, (colour, name) in enumerate(zip(COLOURS, names, strict=True))
        if name
    ]


@login_required
@require_GET
def imitate_detail(request: HttpRequest, pk: int) -> HttpResponse:
    if not selectors.robots_of(request.user).exists():
        return _refusal(request)
    found = _own_request(request, pk)
    state = selectors.imitation_state(found)
    outcome = (state["job"] or {}).get("outcome") or {}
    inferred = (state["inference"] or {}).get("class") or {}
    return render(
        request,
        "learning/imitate_detail.html",
        {
            "req": found,
            "state": state,
            "user_parts": _named_parts(state["part_names"]),
            "inferred_parts": _named_parts(
                [
                    ((state["inference"] or {}).get("mpe") or {}).get("parts", {}).get(c, "")
                    for c in COLOURS
                ]
            ),
            "inferred_from": selectors.trained_on_text(
                (state["inference"] or {}).get("trained_on")
            ),
            "top_probability": max(inferred.values(), default=None),
            "failed_blocks": int(outcome.get("n_blocks") or 0) - int(outcome.get("n_success") or 0),
            "max_displacement_mm": 1000 * float(outcome.get("max_displacement") or 0.0),
        },
    )


@login_required
@require_GET
def imitate_state(request: HttpRequest, pk: int) -> HttpResponse:
    return JsonResponse(selectors.imitation_state(_own_request(request, pk)))


@login_required
@require_POST
def imitate_advance(request: HttpRequest, pk: int) -> HttpResponse:
    found = _own_request(request, pk)
    if found.status in ImitationRequest.OPEN:
        imitation_requests.imitation_request_advance(request_id=found.pk)
        found = _own_request(request, pk)
    return JsonResponse(selectors.imitation_state(found))


def _wants_json(request: HttpRequest) -> bool:
    return "application/json" in request.headers.get("Accept", "")


@login_required
@require_POST
def imitate_choose(request: HttpRequest, pk: int) -> HttpResponse:
    found = _own_request(request, pk)
    try:
        imitation_requests.imitation_request_choose(
            request=found, score=request.POST.get("score", "")
        )
    except ApplicationError as exc:
        if _wants_json(request):
            status = 400 if isinstance(exc, InvalidInput) else 409
            return JsonResponse({"detail": str(exc.detail), "code": exc.code}, status=status)
        messages.error(request, str(exc.detail))
    else:
        if not _wants_json(request):
            messages.success(request, "Your choice went to the robot: it is building it now.")
    if _wants_json(request):
        return JsonResponse(selectors.imitation_state(_own_request(request, pk)))
    return redirect(reverse("learning:imitate-detail", kwargs={"pk": pk}))


@login_required
@require_GET
def imitate_render(request: HttpRequest, pk: int) -> HttpResponse:
    found = _own_request(request, pk)
    job = RobotJob.objects.filter(pk=found.job_id).first() if found.job_id else None
    image_id = (job.outcome or {}).get("render_image_id") if job is not None else None
    if not isinstance(image_id, int):
        raise Http404("The robot has not sent a render yet.")
    # only an image this robot uploaded itself (it may not name another robot's)
    if not ImageUpload.objects.filter(image_id=image_id, client_id=found.client_id).exists():
        raise Http404("No such render.")
    image = Image.objects.get(pk=image_id)
    response = FileResponse(image.file.open("rb"), content_type=f"image/{image.format.lower()}")
    response["Cache-Control"] = "private, max-age=3600"
    return response
