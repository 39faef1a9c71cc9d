"""Writes on campaigns and their HITs: create (validated by the kind), publish, pause, finish."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import timedelta
from decimal import Decimal
from typing import Any

from django.db import transaction
from django.db.models import F, Value
from django.db.models.functions import Coalesce
from django.utils import timezone

from hits.kinds import KindValidationError, get_kind
from hits.models import HIT, Campaign, QualificationRequirement, QualificationType

# At most this many per-item errors are reported at once (the rest are summarised).
MAX_REPORTED_ERRORS = 20


class CampaignStateError(ValueError):
    """The campaign cannot make this transition (e.g. publish a finished campaign)."""


@dataclass(frozen=True)
class HitItem:
    """One HIT to create: its payload, and for gold items the correct answer."""

    payload: Any
    is_gold: bool = False
    gold_answer: Any = None


def _prefixed(prefix: str, errors: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for key, message in errors.items():
        name = f"{prefix}.{key}" if key not in ("", "__all__", None) else prefix
        out[name] = message
    return out


def kind_config_clean(*, kind_name: str, config: Any) -> dict[str, Any]:
    """The kind's cleaned campaign config; errors are named ``config.<field>``."""
    kind = get_kind(kind_name)  # KindValidationError({"kind": ...}) if unknown
    if config is None:
        config = {}
    if not isinstance(config, dict):
        raise KindValidationError({"config": "must be a JSON object"})
    try:
        return kind.validate_config(config)
    except KindValidationError as exc:
        raise KindValidationError(_prefixed("config", exc.errors)) from None


def hit_items_clean(
    *,
    kind_name: str,
    config: dict[str, Any],
    items: list[HitItem],
    label: str = "payloads",
    first_index: int = 0,
) -> list[HitItem]:
    """Validate every item with the kind; all errors at once, named ``<label>[i].<field>``
    (``i`` counts from ``first_index``; uploads count rows from 1).

    Gold answers are validated like workers' answers, under ``<label>[i].gold_answer``.
    """
    kind = get_kind(kind_name)
    cleaned: list[HitItem] = []
    errors: dict[str, Any] = {}
    for i, item in enumerate(items, start=first_index):
        try:
            payload = kind.validate_payload(item.payload, config)
        except KindValidationError as exc:
            errors.update(_prefixed(f"{label}[{i}]", exc.errors))
            continue
        gold_answer = None
        if item.is_gold:
            if item.gold_answer is None:
                errors[f"{label}[{i}].gold_answer"] = "a gold HIT needs its correct answer"
                continue
            try:
                gold_answer = kind.validate_answer(item.gold_answer, payload, config)
            except KindValidationError as exc:
                errors.update(_prefixed(f"{label}[{i}].gold_answer", exc.errors))
                continue
        cleaned.append(HitItem(payload=payload, is_gold=item.is_gold, gold_answer=gold_answer))
    if errors:
        if len(errors) > MAX_REPORTED_ERRORS:
            keys = list(errors)[:MAX_REPORTED_ERRORS]
            extra = len(errors) - MAX_REPORTED_ERRORS
            errors = {k: errors[k] for k in keys} | {label: f"... and {extra} more errors"}
        raise KindValidationError(errors)
    return cleaned


@transaction.atomic
def hits_add(
    *, campaign: Campaign, items: list[HitItem], label: str = "payloads", first_index: int = 0
) -> list[HIT]:
    """Add HITs to a campaign: every item validated first, then all created or none."""
    if campaign.status == Campaign.Status.FINISHED:
        raise CampaignStateError("a finished campaign takes no new HITs")
    cleaned = hit_items_clean(
        kind_name=campaign.kind,
        config=campaign.config,
        items=items,
        label=label,
        first_index=first_index,
    )
    return HIT.objects.bulk_create(
        [
            HIT(
                campaign=campaign,
                payload=item.payload,
                is_gold=item.is_gold,
                gold_answer=item.gold_answer,
            )
            for item in cleaned
        ]
    )


@dataclass(frozen=True)
class RequirementSpec:
    comparator: str
    system: str = ""
    qualification_type: QualificationType | None = None
    value: Decimal | None = None


@transaction.atomic
def campaign_create(
    *,
    kind: str,
    title: str,
    reward: Decimal,
    assignments_per_hit: int,
    assignment_duration: timedelta,
    lifetime: timedelta,
    auto_approval_delay: timedelta,
    description: str = "",
    instructions: str = "",
    config: dict[str, Any] | None = None,
    items: list[HitItem] | None = None,
    requirements: list[RequirementSpec] | None = None,
    owner_user: Any = None,
    owner_client: Any = None,
    publish: bool = False,
) -> Campaign:
    """Create a campaign with its HITs, validated by the kind; nothing is stored on error."""
    if (owner_user is None) == (owner_client is None):
        raise ValueError("a campaign has exactly one owner: a requester or a robot client")
    cleaned_config = kind_config_clean(kind_name=kind, config=config)
    cleaned_items = hit_items_clean(kind_name=kind, config=cleaned_config, items=items or [])
    campaign = Campaign.objects.create(
        kind=kind,
        title=title,
        description=description,
        instructions=instructions,
        reward=reward,
        assignments_per_hit=assignments_per_hit,
        assignment_duration=assignment_duration,
        lifetime=lifetime,
        auto_approval_delay=auto_approval_delay,
        config=cleaned_config,
        owner_user=owner_user,
        owner_client=owner_client,
    )
    HIT.objects.bulk_create(
        [
            HIT(campaign=campaign, payload=i.payload, is_gold=i.is_gold, gold_answer=i.gold_answer)
            for i in cleaned_items
        ]
    )
    for spec in requirements or []:
        QualificationRequirement.objects.create(
            campaign=campaign,
            system=spec.system,
            qualification_type=spec.qualification_type,
            comparator=spec.comparator,
            value=spec.value,
        )
    if publish:
        campaign_publish(campaign=campaign)
        campaign.refresh_from_db()
    return campaign


def campaign_publish(*, campaign: Campaign, now=None) -> bool:
    """draft/paused -> published. The lifetime starts at the first publication.

    Returns False if the campaign was already published; raises CampaignStateError when it
    is finished, has no HITs, or its lifetime is over.
    """
    now = now or timezone.now()
    campaign.refresh_from_db(fields=["status", "expires_at"])
    if campaign.status == Campaign.Status.PUBLISHED:
        return False
    if campaign.status == Campaign.Status.FINISHED:
        raise CampaignStateError(f"{campaign.title!r} is finished and cannot be published again")
    if campaign.expires_at is not None and campaign.expires_at <= now:
        raise CampaignStateError(f"the lifetime of {campaign.title!r} is over")
    if not campaign.hits.exists():
        raise CampaignStateError(f"{campaign.title!r} has no HITs yet: upload some first")
    updated = Campaign.objects.filter(
        pk=campaign.pk, status__in=[Campaign.Status.DRAFT, Campaign.Status.PAUSED]
    ).update(
        status=Campaign.Status.PUBLISHED,
        published_at=Coalesce(F("published_at"), Value(now)),
        expires_at=Coalesce(F("expires_at"), Value(now + campaign.lifetime)),
    )
    return updated == 1


def campaign_pause(*, campaign: Campaign) -> bool:
    """published -> paused (workers keep and may submit what they accepted)."""
    return (
        Campaign.objects.filter(pk=campaign.pk, status=Campaign.Status.PUBLISHED).update(
            status=Campaign.Status.PAUSED
        )
        == 1
    )


def campaign_finish(*, campaign: Campaign) -> bool:
    """Any status -> finished (for good: no new accepts; submitted work can be reviewed)."""
    return (
        Campaign.objects.filter(pk=campaign.pk)
        .exclude(status=Campaign.Status.FINISHED)
        .update(status=Campaign.Status.FINISHED)
        == 1
    )


def campaigns_finish_expired(*, now=None) -> int:
    """Published or paused campaigns whose lifetime is over become finished (idempotent)."""
    now = now or timezone.now()
    return Campaign.objects.filter(
        status__in=[Campaign.Status.PUBLISHED, Campaign.Status.PAUSED], expires_at__lte=now
    ).update(status=Campaign.Status.FINISHED)
