"""Forms of the worker pages and the requester admin."""

from __future__ import annotations

from decimal import Decimal
from typing import Any

from django import forms
from django.core.validators import MaxValueValidator, MinValueValidator

from crowdplatform.core.errors import ApplicationError

from .kinds import KindValidationError, get_kind, kind_choices
from .models import QUALITY_FIELDS, Campaign, QualificationQuestion
from .services.campaigns import (
    LOCKED_AFTER_PUBLISHING,
    CampaignFieldLocked,
    ConfigDoesNotFitHits,
    campaign_changes_clean,
    kind_config_clean,
)
from .services.money import MAX_BONUS


class QualificationTestForm(forms.Form):
    """One required radio group per question; fields are named ``q<question id>``."""

    def __init__(self, *args: Any, questions: list, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.questions = questions
        for q in questions:
            self.fields[f"q{q.pk}"] = forms.TypedChoiceField(
                label=q.text,
                choices=[(i, str(text)) for i, text in enumerate(q.choices)],
                coerce=int,
                widget=forms.RadioSelect,
                error_messages={"required": "Pick an answer."},
            )

    def choices(self) -> dict[int, int]:
        return {q.pk: self.cleaned_data[f"q{q.pk}"] for q in self.questions}


CAMPAIGN_FORM_FIELDS = [
    "kind",
    "title",
    "description",
    "instructions",
    "reward",
    "assignments_per_hit",
    "assignment_duration",
    "lifetime",
    "auto_approval_delay",
    "config",
    "republish_rejected",
    *QUALITY_FIELDS,
]


DURATION_EXAMPLES = {
    "assignment_duration": "00:20:00 for 20 minutes",
    "lifetime": "7 00:00:00 for a week",
    "auto_approval_delay": "3 00:00:00 for three days",
}
DURATION_INVALID = "Enter a duration as [days] hours:minutes:seconds, e.g. 00:20:00 or 7 00:00:00."


class CampaignAdminForm(forms.ModelForm):
    """The campaign form of the admin: the kind is a choice of the registered kinds; the
    checks are the services' (:func:`hits.services.campaign_changes_clean`): the config is
    cleaned by the kind and, on a change, must fit every HIT; the terms workers took the
    HITs on cannot change after publishing. Each refusal is an error on its field. The
    admin then writes through ``campaign_create`` / ``campaign_update``."""

    kind = forms.ChoiceField(choices=())
    #: kind -> names of its setting fields (filled in by :func:`_with_kind_settings`).
    kind_settings: dict[str, list[str]] = {}

    class Meta:
        model = Campaign
        fields = CAMPAIGN_FORM_FIELDS

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.fields["kind"].choices = kind_choices()
        if "config" in self.fields:
            self.fields["config"].required = False
            self.fields["config"].label = "Settings as JSON (advanced)"
        if self.instance.pk:  # the stored settings, not the defaults
            stored = self.instance.config or {}
            prefix = f"{self.instance.kind}__"
            for name in self.kind_settings.get(self.instance.kind, []):
                setting = name.removeprefix(prefix)
                if setting in stored:
                    self.initial[name] = stored[setting]
        for name, example in DURATION_EXAMPLES.items():
            field = self.fields[name]
            field.help_text = f"{field.help_text} Days, then hours:minutes:seconds, e.g. {example}."
            field.error_messages["invalid"] = DURATION_INVALID
        if self.instance.pk and self.instance.hits.exists():
            self.fields["kind"].disabled = True
            self.fields["kind"].help_text = "The kind cannot change once the campaign has HITs."
        if self.instance.pk and (
            self.instance.published_at is not None or self.instance.status != Campaign.Status.DRAFT
        ):
            for name in LOCKED_AFTER_PUBLISHING:
                field = self.fields[name]
                field.help_text = (
                    f"{field.help_text} Fixed since the campaign was published.".strip()
                )

    def service_fields(self) -> dict[str, Any]:
        """The cleaned values, named as the services take them."""
        return {
            name: self.cleaned_data[name]
            for name in CAMPAIGN_FORM_FIELDS
            if name in self.cleaned_data
        }

    def _kind_errors(self, exc: KindValidationError) -> None:
        kind_name = self.cleaned_data.get("kind", "")
        for field, message in exc.errors.items():
            name = str(field).removeprefix("config.").removeprefix("config")
            setting = f"{kind_name}__{name}"
            if name and setting in self.fields and setting in self.changed_data:
                self.add_error(setting, str(message))
            else:
                self.add_error("config", f"{name}: {message}" if name else str(message))

    def _settings_into(self, kind_name: str, config: dict[str, Any]) -> dict[str, Any]:
        """The JSON settings with every setting field the requester changed on top."""
        out = dict(config)
        prefix = f"{kind_name}__"
        for name in self.kind_settings.get(kind_name, []):
            value = self.cleaned_data.get(name)
            if name in self.changed_data and value not in (None, ""):
                out[name.removeprefix(prefix)] = value
        return out

    def clean(self) -> dict[str, Any]:
        data = super().clean()
        if not data.get("kind"):
            return data
        config = data.get("config")
        if config is None:
            config = data["config"] = {}
        if not isinstance(config, dict):
            self.add_error("config", "The config must be a JSON object.")
            return data
        config = data["config"] = self._settings_into(data["kind"], config)
        if not self.instance.pk:
            try:
                data["config"] = kind_config_clean(kind_name=data["kind"], config=config)
            except KindValidationError as exc:
                self._kind_errors(exc)
            return data
        stored = Campaign.objects.get(pk=self.instance.pk)
        fields = self.service_fields()
        try:
            try:
                changes = campaign_changes_clean(campaign=stored, changes=fields)
            except CampaignFieldLocked as exc:
                for name in exc.fields:
                    self.add_error(name, exc.message_for(name))
                # the other fields are checked too, so every error shows at once
                rest = {k: v for k, v in fields.items() if k not in exc.fields}
                changes = campaign_changes_clean(campaign=stored, changes=rest)
        except ConfigDoesNotFitHits as exc:
            for line in exc.lines():
                self.add_error("config", line)
        except KindValidationError as exc:
            self._kind_errors(exc)
        except ApplicationError as exc:
            self.add_error(exc.field if exc.field in self.fields else None, exc.detail)
        else:
            if "config" in changes and "config" in data:
                data["config"] = changes["config"]
        return data


# --------------------------------------------------------------------------- kind settings


def setting_field_name(kind_name: str, setting: str) -> str:
    return f"{kind_name}__{setting}"


def kind_setting_fields() -> dict[str, dict[str, forms.Field]]:
    """Form fields for every kind with a ``config_schema``: kind -> {field name -> field}.

    The type and default come from the kind's cleaned default config (``validate_config({})``),
    the help text, choices and bounds from ``config_schema``; settings without a default
    value (e.g. the grade kind's ``source_campaign``) are left to the JSON field.
    """
    out: dict[str, dict[str, forms.Field]] = {}
    for kind_name, _label in kind_choices():
        kind = get_kind(kind_name)
        schema = getattr(kind, "config_schema", None)
        if not schema:
            continue
        try:
            defaults = kind.validate_config({})
        except KindValidationError:
            continue
        fields: dict[str, forms.Field] = {}
        for setting, spec in schema.items():
            default = defaults.get(setting)
            common: dict[str, Any] = {
                "required": False,
                "initial": default,
                "label": setting.replace("_", " "),
                "help_text": f"{spec.get('help', '')} Default: {default}.".strip(),
            }
            bounds = {
                k: v
                for k, v in (("min_value", spec.get("min")), ("max_value", spec.get("max")))
                if v is not None
            }
            field: forms.Field
            if "choices" in spec:
                field = forms.ChoiceField(choices=[(c, c) for c in spec["choices"]], **common)
            elif isinstance(default, bool):
                field = forms.BooleanField(**common)
            elif isinstance(default, int):
                field = forms.IntegerField(**common, **bounds)
            elif isinstance(default, float):
                field = forms.FloatField(**common, **bounds)
            elif isinstance(default, str):
                field = forms.CharField(**common)
            else:
                continue
            fields[setting_field_name(kind_name, setting)] = field
        if fields:
            out[kind_name] = fields
    return out


def _with_kind_settings(cls: type[CampaignAdminForm]) -> type[CampaignAdminForm]:
    """Declare the kinds' setting fields on the form (the admin builds its form class from
    the declared fields, so they must exist before a request)."""
    cls.kind_settings = {k: list(f) for k, f in kind_setting_fields().items()}
    for fields in kind_setting_fields().values():
        cls.base_fields.update(fields)
        cls.declared_fields.update(fields)
    return cls


CampaignAdminForm = _with_kind_settings(CampaignAdminForm)


class HitUploadForm(forms.Form):
    file = forms.FileField(
        help_text=(
            "CSV: one HIT per row; a column 'payload' holds the payload as JSON, otherwise "
            "every column is one payload field (JSON values are decoded). Optional columns "
            "'is_gold' and 'gold_answer' (JSON). JSON: a list of payloads, or of objects "
            '{"payload": ..., "is_gold": true, "gold_answer": ...}.'
        )
    )
    all_gold = forms.BooleanField(
        required=False, help_text="Every uploaded row is a gold HIT (rows need a gold_answer)."
    )


class ReasonForm(forms.Form):
    reason = forms.CharField(
        widget=forms.Textarea(attrs={"rows": 3}),
        max_length=500,
        help_text="Shown to the worker.",
    )


class BonusForm(forms.Form):
    amount = forms.DecimalField(
        max_digits=8,
        decimal_places=2,
        validators=[MinValueValidator(Decimal("0.01")), MaxValueValidator(MAX_BONUS)],
    )
    reason = forms.CharField(max_length=500, help_text="Shown to the worker.")


class QualificationQuestionForm(forms.ModelForm):
    """A multiple-choice question: a list of at least two options, the right one indexed."""

    class Meta:
        model = QualificationQuestion
        fields = ["order", "text", "choices", "correct_choice"]

    def clean(self) -> dict[str, Any]:
        data = super().clean()
        choices = data.get("choices")
        if choices is not None:
            if (
                not isinstance(choices, list)
                or len(choices) < 2
                or not all(isinstance(c, str) and c.strip() for c in choices)
            ):
                self.add_error("choices", 'Give at least two options as a JSON list: ["a", "b"].')
            elif data.get("correct_choice") is not None and data["correct_choice"] >= len(choices):
                self.add_error(
                    "correct_choice", f"Must be 0..{len(choices) - 1} (an index into the choices)."
                )
        return data
