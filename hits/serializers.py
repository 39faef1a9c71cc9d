"""Serializers of the robot REST API for campaigns (explicit fields, every input checked)."""

from __future__ import annotations

from datetime import timedelta
from decimal import Decimal
from typing import Any

from drf_spectacular.utils import extend_schema_field
from rest_framework import serializers

from crowdplatform.core import http
from crowdplatform.core.api import RejectUnknownFields
from crowdplatform.core.jobspec import JobSpecField

from .kinds import KindValidationError
from .models import Campaign, QualificationRequirement
from .selectors import progress_of
from .services import HitItem, RequirementSpec, hit_items_clean, kind_config_clean

MAX_PAYLOADS = 5000
DAY = 86400


class RequirementSerializer(serializers.Serializer):
    """A system qualification requirement, e.g. approval rate >= 90."""

    system = serializers.ChoiceField(choices=QualificationRequirement.System.choices)
    comparator = serializers.ChoiceField(choices=QualificationRequirement.Comparator.choices)
    value = serializers.DecimalField(
        max_digits=10, decimal_places=2, required=False, allow_null=True, min_value=Decimal(0)
    )

    def validate(self, attrs: dict[str, Any]) -> dict[str, Any]:
        if attrs["comparator"] != "exists" and attrs.get("value") is None:
            raise serializers.ValidationError({"value": "a value is needed with this comparator"})
        return attrs


class GoldItemSerializer(serializers.Serializer):
    payload = serializers.JSONField()
    answer = serializers.JSONField(help_text="The correct answer (validated like a worker's).")


class CampaignCreateSerializer(RejectUnknownFields, serializers.Serializer):
    kind = serializers.CharField(max_length=40)
    title = serializers.CharField(max_length=200)
    description = serializers.CharField(allow_blank=True, required=False, default="")
    instructions = serializers.CharField(allow_blank=True, required=False, default="")
    reward = serializers.DecimalField(
        max_digits=8, decimal_places=2, min_value=Decimal(0), max_value=Decimal(100)
    )
    assignments_per_hit = serializers.IntegerField(min_value=1, max_value=100)
    assignment_duration_seconds = serializers.IntegerField(min_value=30, max_value=7 * DAY)
    lifetime_seconds = serializers.IntegerField(min_value=60, max_value=365 * DAY)
    auto_approval_delay_seconds = serializers.IntegerField(min_value=0, max_value=30 * DAY)
    config = serializers.JSONField(required=False, default=dict)
    payloads = serializers.ListField(
        child=serializers.JSONField(), min_length=1, max_length=MAX_PAYLOADS
    )
    gold = serializers.ListField(
        child=GoldItemSerializer(), required=False, default=list, max_length=MAX_PAYLOADS
    )
    requirements = serializers.ListField(
        child=RequirementSerializer(), required=False, default=list, max_length=20
    )
    publish = serializers.BooleanField(required=False, default=False)
    callback_url = serializers.URLField(
        required=False,
        allow_blank=True,
        default="",
        max_length=500,
        help_text=(
            "Where the platform POSTs this campaign's events (assignment.submitted, "
            "campaign.finished), signed with the client's webhook secret."
        ),
    )

    on_finish_job = JobSpecField()

    def validate_callback_url(self, value: str) -> str:
        if value:
            try:
                http.url_check(value, field="callback_url")
            except http.UrlRejected as exc:
                raise serializers.ValidationError(str(exc)) from None
        return value

    def validate(self, attrs: dict[str, Any]) -> dict[str, Any]:
        """The kind validates config, payloads and gold answers; errors name the field,
        e.g. ``payloads[3].cells`` or ``gold[0].gold_answer.cells``."""
        try:
            config = kind_config_clean(kind_name=attrs["kind"], config=attrs.get("config"))
            errors: dict[str, Any] = {}
            items = [HitItem(payload=p) for p in attrs["payloads"]]
            gold = [
                HitItem(payload=g["payload"], is_gold=True, gold_answer=g["answer"])
                for g in attrs.get("gold", [])
            ]
            try:
                items = hit_items_clean(kind_name=attrs["kind"], config=config, items=items)
            except KindValidationError as exc:
                errors.update(exc.errors)
            if gold:
                try:
                    gold = hit_items_clean(
                        kind_name=attrs["kind"], config=config, items=gold, label="gold"
                    )
                except KindValidationError as exc:
                    errors.update(exc.errors)
            if errors:
                raise KindValidationError(errors)
        except KindValidationError as exc:
            raise serializers.ValidationError(exc.errors) from None
        attrs["config"] = config
        attrs["items"] = items + gold
        return attrs

    def to_service_kwargs(self, **owner: Any) -> dict[str, Any]:
        d = self.validated_data
        return {
            "kind": d["kind"],
            "title": d["title"],
            "description": d["description"],
            "instructions": d["instructions"],
            "reward": d["reward"],
            "assignments_per_hit": d["assignments_per_hit"],
            "assignment_duration": timedelta(seconds=d["assignment_duration_seconds"]),
            "lifetime": timedelta(seconds=d["lifetime_seconds"]),
            "auto_approval_delay": timedelta(seconds=d["auto_approval_delay_seconds"]),
            "config": d["config"],
            "items": d["items"],
            "requirements": [
                RequirementSpec(
                    system=r["system"], comparator=r["comparator"], value=r.get("value")
                )
                for r in d["requirements"]
            ],
            "publish": d["publish"],
            "callback_url": d["callback_url"],
            "on_finish_job": d.get("on_finish_job"),
            **owner,
        }


class ProgressSerializer(serializers.Serializer):
    hits = serializers.IntegerField(help_text="HITs (gold HITs not counted).")
    needed = serializers.IntegerField(help_text="HITs x assignments per HIT.")
    approved = serializers.IntegerField()
    submitted = serializers.IntegerField(help_text="Submitted, waiting for review.")
    accepted = serializers.IntegerField(help_text="Being worked on now.")
    rejected = serializers.IntegerField()
    percent_done = serializers.IntegerField(help_text="approved / needed, in percent.")


class RequirementOutSerializer(serializers.ModelSerializer):
    qualification_type = serializers.CharField(
        source="qualification_type.name", default=None, read_only=True
    )

    class Meta:
        model = QualificationRequirement
        fields = ["system", "qualification_type", "comparator", "value"]


class CampaignSerializer(serializers.ModelSerializer):
    assignment_duration_seconds = serializers.SerializerMethodField()
    lifetime_seconds = serializers.SerializerMethodField()
    auto_approval_delay_seconds = serializers.SerializerMethodField()
    progress = serializers.SerializerMethodField()
    requirements = RequirementOutSerializer(many=True, read_only=True)
    gold_hits = serializers.SerializerMethodField()
    callback_url = serializers.CharField(read_only=True, help_text='"" when none was given.')
    on_finish_job = serializers.JSONField(
        read_only=True,
        allow_null=True,
        help_text="The robot job made for you when the campaign finishes, or null.",
    )
    # Plain text, not an enum: "status" enums of other apps would collide in the schema.
    status = serializers.CharField(
        read_only=True, help_text="draft | published | paused | finished"
    )

    class Meta:
        model = Campaign
        fields = [
            "id",
            "kind",
            "title",
            "description",
            "instructions",
            "reward",
            "assignments_per_hit",
            "assignment_duration_seconds",
            "lifetime_seconds",
            "auto_approval_delay_seconds",
            "config",
            "callback_url",
            "on_finish_job",
            "status",
            "requirements",
            "progress",
            "gold_hits",
            "created_at",
            "published_at",
            "expires_at",
        ]
        read_only_fields = fields

    def get_assignment_duration_seconds(self, obj: Campaign) -> int:
        return int(obj.assignment_duration.total_seconds())

    def get_lifetime_seconds(self, obj: Campaign) -> int:
        return int(obj.lifetime.total_seconds())

    def get_auto_approval_delay_seconds(self, obj: Campaign) -> int:
        return int(obj.auto_approval_delay.total_seconds())

    def get_gold_hits(self, obj: Campaign) -> int:
        n = getattr(obj, "n_gold", None)
        return n if n is not None else obj.hits.filter(is_gold=True).count()

    @extend_schema_field(ProgressSerializer)
    def get_progress(self, obj: Campaign) -> dict[str, int]:
        return progress_of(obj)


class AnswerSerializer(serializers.Serializer):
    assignment_id = serializers.IntegerField()
    worker_id = serializers.IntegerField()
    answer = serializers.JSONField()
    submitted_at = serializers.DateTimeField()
    approved_at = serializers.DateTimeField()


class HitResultSerializer(serializers.Serializer):
    hit_id = serializers.IntegerField()
    payload = serializers.JSONField()
    is_gold = serializers.BooleanField()
    answers = AnswerSerializer(many=True)
    aggregate = serializers.JSONField(
        allow_null=True,
        help_text=(
            "The kind's aggregate of the approved answers (null if none); for a HIT a "
            'supervisor decided, {"adjudicated": true, "answer": <the answer that stands>}.'
        ),
    )
    adjudication = serializers.JSONField(
        required=False,
        allow_null=True,
        help_text="A supervisor's final decision: decision, assignment_id, answer, reason.",
    )


class CampaignResultsSerializer(serializers.Serializer):
    campaign = serializers.IntegerField()
    kind = serializers.CharField()
    status = serializers.CharField()
    progress = ProgressSerializer()
    count = serializers.IntegerField(help_text="HITs in all pages.")
    next = serializers.URLField(allow_null=True)
    previous = serializers.URLField(allow_null=True)
    results = HitResultSerializer(many=True)


class DetailSerializer(serializers.Serializer):
    detail = serializers.CharField()
    code = serializers.CharField(
        required=False, help_text="Stable, machine-readable (e.g. campaign_state)."
    )
