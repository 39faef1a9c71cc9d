from django import forms
from django.contrib.admin.forms import AdminAuthenticationForm
from django.contrib.auth import get_user_model
from django.contrib.auth.forms import AuthenticationForm, UserCreationForm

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


class ThrottledLoginForm(AuthenticationForm):
    """The site's log-in form (failures are counted by django-axes: accounts.lockout)."""


class ThrottledAdminLoginForm(AdminAuthenticationForm):
    """The admin's log-in form (failures are counted by django-axes: accounts.lockout)."""
