"""Log-in protection with django-axes: limits read from our settings at call time.

Failed log-ins are counted per (account, client address) in the database, so every web
process sees the same count; at ``LOGIN_FAILURE_LIMIT`` failures that account is locked
*from that address* for ``LOGIN_FAILURE_WINDOW`` seconds. The address is the client's,
not the proxy's: behind the TLS proxy the client is the last address the proxy appended
to ``X-Forwarded-For`` (``TRUSTED_PROXY_COUNT`` proxies in front; 0 uses ``REMOTE_ADDR``),
so an attacker elsewhere cannot lock an account for its owner by guessing at its name.
"""

from __future__ import annotations

from datetime import timedelta

from axes.backends import AxesStandaloneBackend
from django.conf import settings
from django.contrib import messages
from django.shortcuts import render


def client_address(request) -> str:
    """The client's address: with ``TRUSTED_PROXY_COUNT`` = N proxies in front, each
    appends the address it saw to ``X-Forwarded-For``, so the N-th entry from the right is
    what the outermost proxy saw (entries further left are the client's own claims)."""
    count = int(settings.TRUSTED_PROXY_COUNT)
    remote = request.META.get("REMOTE_ADDR", "")
    if count <= 0:
        return remote
    chain = [
        a.strip() for a in request.META.get("HTTP_X_FORWARDED_FOR", "").split(",") if a.strip()
    ]
    return chain[-count] if len(chain) >= count else remote


def failure_limit(request=None, credentials=None) -> int:
    return int(settings.LOGIN_FAILURE_LIMIT)


def cool_off(request=None) -> timedelta:
    return timedelta(seconds=int(settings.LOGIN_FAILURE_WINDOW))


def locked_out(request, original_response=None, credentials=None):
    """The log-in page again, saying why, with 429 (the admin's own page for the admin)."""
    minutes = max(1, int(settings.LOGIN_FAILURE_WINDOW) // 60)
    message = (
        f"Too many failed log-ins for this account from your address; try again in "
        f"{minutes} minutes."
    )
    if request.path.startswith("/admin/"):
        from django.contrib import admin

        messages.error(request, message)
        response = admin.site.login(request)
        if hasattr(response, "render"):
            response.render()
        response.status_code = 429
        return response
    from crowdplatform.accounts.forms import ThrottledLoginForm

    form = ThrottledLoginForm(request, initial={"username": request.POST.get("username", "")})
    return render(
        request,
        "registration/login.html",
        {"form": form, "lockout_message": message},
        status=429,
    )


class LoginProtectionBackend(AxesStandaloneBackend):
    """Axes' check on every web log-in; programmatic ``authenticate()`` calls without a
    request (management commands, tests' ``client.login``) are not counted."""

    def authenticate(self, request, username=None, password=None, **kwargs):
        if request is None:
            return None
        return super().authenticate(request, username=username, password=password, **kwargs)
