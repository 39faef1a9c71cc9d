import hashlib

from django import forms
from django.conf import settings
from django.contrib.admin.forms import AdminAuthenticationForm
from django.contrib.auth import get_user_model
from django.contrib.auth.forms import AuthenticationForm, UserCreationForm
from django.core.cache import cache

from crowdplatform.accounts.models import WorkerProfile


class SignupForm(UserCreationForm):
    email = forms.EmailField(required=False)
    display_name = forms.CharField(
        max_length=80, required=False, help_text="Shown on leaderboards instead of your username."
    )

    class Meta(UserCreationForm.Meta):
        model = get_user_model()
        fields = ("username", "email")


class ProfileForm(forms.ModelForm):
    class Meta:
        model = WorkerProfile
        fields = ("display_name",)


class LoginThrottleMixin:
    """Refuse a log-in after too many failures for one username from one address.

    Failures are counted in the cache for ``LOGIN_FAILURE_WINDOW`` seconds (default 900)
    per (client address, lower-cased username); at ``LOGIN_FAILURE_LIMIT`` (default 10)
    further attempts are refused, right password or not, until the window has passed.
    A successful log-in clears the count.
    """

    def _throttle_key(self) -> str:
        request = getattr(self, "request", None)
        address = request.META.get("REMOTE_ADDR", "") if request is not None else ""
        username = (self.data.get("username") or "").strip().lower()
        digest = hashlib.sha256(f"{address}|{username}".encode()).hexdigest()
        return f"login-failures:{digest}"

    def clean(self):
        limit = int(settings.LOGIN_FAILURE_LIMIT)
        window = int(settings.LOGIN_FAILURE_WINDOW)
        key = self._throttle_key()
        if cache.get(key, 0) >= limit:
            raise forms.ValidationError(
                f"Too many failed log-ins for this account from your address; "
                f"try again in {window // 60} minutes.",
                code="throttled",
            )
        try:
            cleaned = super().clean()
        except forms.ValidationError:
            if cache.add(key, 1, timeout=window) is False:
                try:
                    cache.incr(key)
                except ValueError:  # expired between add and incr
                    cache.add(key, 1, timeout=window)
            raise
        cache.delete(key)
        return cleaned


class ThrottledLoginForm(LoginThrottleMixin, AuthenticationForm):
    """The site's log-in form."""


class ThrottledAdminLoginForm(LoginThrottleMixin, AdminAuthenticationForm):
    """The admin's log-in form."""
