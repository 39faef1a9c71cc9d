"""Worker pages: sign up, profile; and the /api/v1/me/ endpoint."""

from __future__ import annotations

from django.apps import apps
from django.conf import settings
from django.contrib import messages
from django.contrib.auth import login
from django.contrib.auth.decorators import login_required
from django.shortcuts import redirect, render
from django.views.decorators.http import require_http_methods
from drf_spectacular.utils import extend_schema, inline_serializer
from rest_framework import serializers
from rest_framework.decorators import api_view
from rest_framework.request import Request
from rest_framework.response import Response

from crowdplatform.accounts.forms import ProfileForm, SignupForm
from crowdplatform.accounts.lockout import client_address
from crowdplatform.accounts.selectors import robot_client_of, user_is_requester
from crowdplatform.accounts.services import profile_get_or_create, signup_allowed, worker_signup


@require_http_methods(["GET", "POST"])
def signup(request):
    if request.user.is_authenticated:
        return redirect("home")
    form = SignupForm(request.POST or None)
    if request.method == "POST" and form.is_valid():
        if not signup_allowed(address=client_address(request)):
            limit = settings.SIGNUP_LIMIT_PER_HOUR
            form.add_error(
                None,
                f"Too many new accounts from your address (at most {limit} an hour); "
                "try again later.",
            )
            return render(request, "accounts/signup.html", {"form": form}, status=429)
        user = worker_signup(
            username=form.cleaned_data["username"],
            password=form.cleaned_data["password1"],
            email=form.cleaned_data.get("email", ""),
            display_name=form.cleaned_data.get("display_name", ""),
        )
        login(request, user, backend="django.contrib.auth.backends.ModelBackend")
        name = form.cleaned_data.get("display_name") or user.get_username()
        messages.success(request, f"Welcome, {name}! Your account is ready.")
        return redirect("profile")
    return render(request, "accounts/signup.html", {"form": form})


def profile_sections(user) -> list[dict]:
    """Sections other apps add to the profile page.

    An app config may define ``profile_section(user) -> dict | None`` returning
    ``{"title": ..., "template": ..., "context": {...}}``.
    """
    sections = []
    for config in apps.get_app_configs():
        hook = getattr(config, "profile_section", None)
        if callable(hook):
            section = hook(user)
            if section:
                sections.append(section)
    return sections


@login_required
@require_http_methods(["GET", "POST"])
def profile(request):
    profile_obj = profile_get_or_create(user=request.user)
    form = ProfileForm(request.POST or None, instance=profile_obj)
    if request.method == "POST" and form.is_valid():
        form.save()
        messages.success(request, "Profile saved.")
        return redirect("profile")
    return render(
        request,
        "accounts/profile.html",
        {"form": form, "profile": profile_obj, "sections": profile_sections(request.user)},
    )


MeSerializer = inline_serializer(
    "Me",
    fields={
        "kind": serializers.ChoiceField(choices=["worker", "robot_client"]),
        "username": serializers.CharField(),
        "display_name": serializers.CharField(required=False),
        "is_requester": serializers.BooleanField(required=False),
        "is_staff": serializers.BooleanField(required=False),
        "robot_client": inline_serializer(
            "MeRobotClient",
            fields={
                "id": serializers.IntegerField(),
                "name": serializers.CharField(),
                "verified": serializers.BooleanField(),
            },
            required=False,
        ),
    },
)


@extend_schema(responses=MeSerializer, summary="Who am I?")
@api_view(["GET"])
def me(request: Request) -> Response:
    """Tells the caller who they are: a worker (session) or a robot client (token)."""
    client = robot_client_of(request)
    if client is not None:
        return Response(
            {
                "kind": "robot_client",
                "username": client.owner.get_username(),
                "robot_client": {"id": client.pk, "name": client.name, "verified": client.verified},
            }
        )
    user = request.user
    profile_obj = profile_get_or_create(user=user)
    return Response(
        {
            "kind": "worker",
            "username": user.get_username(),
            "display_name": profile_obj.name,
            "is_requester": user_is_requester(user),
            "is_staff": user.is_staff,
        }
    )
