"""Serializers of the robot-job API: the job as a robot sees it, and the three reports
(claim, progress, outcome), each refusing fields it does not take."""

from __future__ import annotations

from django.conf import settings
from rest_framework import serializers

from crowdplatform.core.api import RejectUnknownFields
from crowdplatform.core.errors import InvalidInput
from robots.jobs.models import RobotJob
from robots.jobs.services import MAX_CLAIM, json_object_check

CLAIM_ID = r"^[A-Za-z0-9._:-]{1,64}$"


class RobotJobSerializer(serializers.ModelSerializer):
    # Plain text, not enums: "status" and "kind" enums of other apps would collide in the schema.
    kind = serializers.CharField(read_only=True, help_text=" | ".join(RobotJob.Kind.values))
    status = serializers.CharField(read_only=True, help_text=" | ".join(RobotJob.Status.values))

    class Meta:
        model = RobotJob
        fields = [
            "id",
            "kind",
            "key",
            "source",
            "payload",
            "status",
            "claim_id",
            "attempts",
            "lease_until",
            "progress",
            "outcome",
            "created_at",
            "claimed_at",
            "started_at",
            "finished_at",
        ]
        read_only_fields = fields


def _json_object(field: str):
    def check(value):
        try:
            return json_object_check(value, field=field)
        except InvalidInput as exc:
            raise serializers.ValidationError(exc.detail) from None

    return check


class RobotJobClaimCreateSerializer(RejectUnknownFields, serializers.Serializer):
    claim_id = serializers.RegexField(
        CLAIM_ID,
        help_text="Your id for this claim (e.g. a UUID), 1-64 of A-Z a-z 0-9 . _ : -. "
        "Sending the same claim again returns the jobs it took and claims nothing more.",
    )
    lease_seconds = serializers.IntegerField(
        required=False,
        min_value=1,
        help_text="Lease of the claimed jobs (default ROBOT_JOB_LEASE_SECONDS, at most "
        "ROBOT_JOB_MAX_LEASE_SECONDS); each progress report renews it.",
    )
    limit = serializers.IntegerField(
        required=False, default=1, min_value=1, max_value=MAX_CLAIM, help_text="Jobs to take."
    )
    kinds = serializers.ListField(
        child=serializers.ChoiceField(choices=RobotJob.Kind.choices),
        required=False,
        allow_empty=False,
        help_text="Take only jobs of these kinds.",
    )

    def validate_lease_seconds(self, value: int) -> int:
        longest = int(settings.ROBOT_JOB_MAX_LEASE_SECONDS)
        if value > longest:
            raise serializers.ValidationError(f"At most {longest} seconds.")
        return value


class RobotJobClaimSerializer(serializers.Serializer):
    claim_id = serializers.CharField()
    jobs = RobotJobSerializer(many=True, help_text="The claimed jobs, oldest first; may be empty.")


class RobotJobProgressCreateSerializer(RejectUnknownFields, serializers.Serializer):
    claim_id = serializers.RegexField(
        CLAIM_ID,
        required=False,
        help_text="The claim you hold the job by; if it no longer holds it, a 409.",
    )
    progress = serializers.JSONField(
        validators=[_json_object("progress")],
        help_text='A JSON object (replaces the last report), e.g. {"placed": 12, "of": 30}.',
    )


class RobotJobOutcomeCreateSerializer(RejectUnknownFields, serializers.Serializer):
    claim_id = serializers.RegexField(
        CLAIM_ID,
        required=False,
        help_text="The claim you hold the job by; if it no longer holds it, a 409.",
    )
    # Plain text, not an enum (see RobotJobSerializer); checked in validate_status.
    status = serializers.CharField(help_text="done | failed")
    outcome = serializers.JSONField(
        required=False,
        validators=[_json_object("outcome")],
        help_text="A JSON object: what happened (final; the same report again changes nothing).",
    )

    def validate_status(self, value: str) -> str:
        if value not in (RobotJob.Status.DONE, RobotJob.Status.FAILED):
            raise serializers.ValidationError("Choose done or failed.")
        return value
