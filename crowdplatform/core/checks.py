"""System check: every declared application setting has a value of its type and range.

Runs with ``manage.py check`` (and so before ``runserver``, ``migrate`` and in CI's
``check --deploy``), on the values in force, so a bad override in a settings file or a
test is caught as well as a bad environment variable (those fail at start already).
"""

from __future__ import annotations

from django.conf import settings
from django.core.checks import Error, register


@register()
def declared_settings_check(app_configs=None, **kwargs) -> list[Error]:
    errors: list[Error] = []
    for declared in settings.APP_SETTINGS:
        if not hasattr(settings, declared.name):
            errors.append(Error(f"{declared.name} is declared but not set.", id="core.E001"))
            continue
        problem = declared.problem(getattr(settings, declared.name))
        if problem:
            hint = f"Set {declared.env} in the environment." if declared.env else None
            errors.append(Error(problem, hint=hint, id="core.E002"))
    return errors
