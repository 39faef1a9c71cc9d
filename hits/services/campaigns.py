"""Writes on campaigns and their HITs: create and update (validated by the kind), publish,
pause, finish.

Once a campaign has been published, workers have taken its HITs on its terms: the reward,
the assignments per HIT and the three durations (:data:`LOCKED_AFTER_PUBLISHING`) no longer
change. A new config must fit every HIT the campaign already has (payloads and gold
answers were validated under the old one). Finishing a robot client's campaign tells the
client (``campaign.finished``, :mod:`hits.events`) in the same transaction.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import timedelta
from decimal import Decimal
from typing import Any

from django.core.exceptions import ValidationError
from django.db import transaction
from django.db.models import F, Q, Value
from django.db.models.functions import Coalesce
from django.utils import timezone

from crowdplatform.core import http
from crowdplatform.core.errors import Conflict, InvalidInput
from crowdplatform.core.jobspec import job_spec_check
from hits import events
from hits.kinds import KindValidationError, get_kind
from hits.models import (
    HIT,
    QUALITY_FIELDS,
    Campaign,
    QualificationRequirement,
    QualificationType,
)

# At most this many per-item errors are reported at once (the rest are summarised).
MAX_REPORTED_ERRORS = 20

#: The terms workers take a HIT on: fixed once the campaign has been published.
LOCKED_AFTER_PUBLISHING = (
    "reward",
    "assignments_per_hit",
    "assignment_duration",
    "lifetime",
    "auto_approval_delay",
)
#: What :func:`campaign_update` may change (status, owner and dates have their own services).
UPDATABLE_FIELDS = frozenset(
    {
        "kind",
        "title",
        "description",
        "instructions",
        "config",
        "republish_rejected",
        *QUALITY_FIELDS,
        "callback_url",
        *LOCKED_AFTER_PUBLISHING,
    }
)


class CampaignStateError(Conflict, ValueError):
    """The campaign cannot make this transition (e.g. publish a finished campaign)."""

    default_code = "campaign_state"


class CampaignFieldLocked(CampaignStateError):
    """Terms of a published campaign that a change tried to alter. ``fields`` names them
    all (``field`` is the first, for the API's ``{field: [detail]}`` body)."""

    default_code = "locked_after_publishing"

    def __init__(self, fields: list[str]) -> None:
        self.fields = list(fields)
        names = ", ".join(self.label(f) for f in self.fields)
        super().__init__(
            f"{names} cannot change after the campaign was published "
            "(workers take its HITs on these terms)",
            field=self.fields[0],
        )

    @staticmethod
    def label(field: str) -> str:
        return Campaign._meta.get_field(field).verbose_name

    def message_for(self, field: str) -> str:
        return (
            f"The {self.label(field)} cannot change after the campaign was published "
            "(workers take its HITs on these terms)."
        )


class ConfigDoesNotFitHits(KindValidationError):
    """A new config that some HITs of the campaign do not fit.

    ``misfits`` lists ``(hit_id, field, message)`` for the first
    :data:`MAX_REPORTED_ERRORS` of them; ``more`` counts the others. ``errors`` names
    them ``hits[<id>].<field>``.
    """

    def __init__(self, misfits: list[tuple[int, str, str]], more: int = 0) -> None:
        self.misfits = misfits
        self.more = more
        errors: dict[str, Any] = {f"hits[{pk}].{field}": msg for pk, field, msg in misfits}
        if more:
            errors["hits"] = f"... and {more} more HITs do not fit"
        super().__init__(errors)

    def lines(self) -> list[str]:
        out = [
            f"HIT {pk} does not fit this config: {field}: {message}"
            for pk, field, message in self.misfits
        ]
        if self.more:
            out.append(f"... and {self.more} more HITs do not fit it.")
        return out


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
    owner_client: Any = None,
    owner_user: Any = None,
) -> list[HitItem]:
    """Validate every item with the kind; all errors at once, named ``<label>[i].<field>``
    (``i`` counts from ``first_index``; uploads count rows from 1).

    With an owner, a kind that checks ownership (``validate_payload_for_owner``, e.g. the
    outline kind: a robot may show workers only images it uploaded) checks it too.

    Gold answers are validated like workers' answers, under ``<label>[i].gold_answer``.
    """
    kind = get_kind(kind_name)
    for_owner = getattr(kind, "validate_payload_for_owner", None)
    owned = for_owner is not None and (owner_client is not None or owner_user is not None)
    cleaned: list[HitItem] = []
    errors: dict[str, Any] = {}
    for i, item in enumerate(items, start=first_index):
        try:
            if owned:
                payload = for_owner(
                    item.payload, config, owner_client=owner_client, owner_user=owner_user
                )
            else:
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


def hits_misfitting(*, campaign: Campaign, kind_name: str, config: dict[str, Any]) -> None:
    """Check every HIT of the campaign (payload, and the gold answer of gold HITs) against
    ``config``; raise :class:`ConfigDoesNotFitHits` naming the HITs that do not fit."""
    kind = get_kind(kind_name)
    misfits: list[tuple[int, str, str]] = []
    more = 0
    rows = (
        HIT.objects.filter(campaign_id=campaign.pk)
        .order_by("pk")
        .values_list("pk", "payload", "is_gold", "gold_answer")
    )
    for pk, payload, is_gold, gold_answer in rows.iterator(chunk_size=2000):
        try:
            cleaned = kind.validate_payload(payload, config)
            if is_gold:
                try:
                    kind.validate_answer(gold_answer, cleaned, config)
                except KindValidationError as exc:
                    raise KindValidationError(_prefixed("gold_answer", exc.errors)) from None
        except KindValidationError as exc:
            if len(misfits) < MAX_REPORTED_ERRORS:
                field, message = next(iter(exc.errors.items()), ("payload", "invalid"))
                misfits.append((pk, str(field), str(message)))
            else:
                more += 1
    if misfits:
        raise ConfigDoesNotFitHits(misfits, more)


def _campaign_published(campaign: Campaign) -> bool:
    return campaign.published_at is not None or campaign.status != Campaign.Status.DRAFT


def campaign_changes_clean(*, campaign: Campaign, changes: dict[str, Any]) -> dict[str, Any]:
    """The fields of ``changes`` that differ from the stored ``campaign``, cleaned.

    Raises
    ------
    CampaignStateError
        ``kind`` changes while the campaign has HITs (``field="kind"``).
    CampaignFieldLocked
        A field of :data:`LOCKED_AFTER_PUBLISHING` changes after the first publication.
    InvalidInput
        A value the model refuses (``field`` names it; e.g. a reward below 0, a
        ``callback_url`` pointing at a private host).
    KindValidationError
        The config is invalid for the kind (``config.<field>``), or
        :class:`ConfigDoesNotFitHits` when some HITs do not fit the new config.
    """
    unknown = set(changes) - UPDATABLE_FIELDS
    if unknown:
        raise TypeError(f"campaign_update cannot change {', '.join(sorted(unknown))}")
    kind_name = changes.get("kind", campaign.kind)
    cleaned: dict[str, Any] = {}
    for name, value in changes.items():
        if name == "config":
            value = kind_config_clean(kind_name=kind_name, config=value)
        else:
            if name == "callback_url":
                value = (value or "").strip()
            try:
                value = Campaign._meta.get_field(name).clean(value, campaign)
            except ValidationError as exc:
                raise InvalidInput(" ".join(exc.messages), field=name) from None
        if getattr(campaign, name) != value:
            cleaned[name] = value
    if "kind" in cleaned and HIT.objects.filter(campaign_id=campaign.pk).exists():
        raise CampaignStateError("The kind cannot change once the campaign has HITs.", field="kind")
    if _campaign_published(campaign):
        locked = [name for name in LOCKED_AFTER_PUBLISHING if name in cleaned]
        if locked:
            raise CampaignFieldLocked(locked)
    if cleaned.get("callback_url"):
        try:
            http.url_check(cleaned["callback_url"], field="callback_url")
        except http.UrlRejected as exc:
            raise InvalidInput(str(exc), field="callback_url") from None
    if "config" in cleaned or "kind" in cleaned:
        config = cleaned.get("config", campaign.config)
        if "kind" in cleaned and "config" not in cleaned:
            config = kind_config_clean(kind_name=kind_name, config=config)
            if config != campaign.config:
                cleaned["config"] = config
        hits_misfitting(campaign=campaign, kind_name=kind_name, config=config)
    return cleaned


@transaction.atomic
def campaign_update(*, campaign: Campaign, **fields: Any) -> Campaign:
    """Change a campaign's settings (see :func:`campaign_changes_clean` for the rules).

    The campaign row is locked while the change is checked and written, so a publication
    cannot slip in between. Returns the stored campaign; nothing changes on error.
    """
    locked = Campaign.objects.select_for_update().get(pk=campaign.pk)
    changes = campaign_changes_clean(campaign=locked, changes=fields)
    if changes:
        for name, value in changes.items():
            setattr(locked, name, value)
        locked.save(update_fields=list(changes))
    return locked


@transaction.atomic
def hits_add(
    *, campaign: Campaign, items: list[HitItem], label: str = "payloads", first_index: int = 0
) -> list[HIT]:
    """Add HITs to a campaign: every item validated first, then all created or none.

    The campaign row is locked, so the items are checked against the config that is
    stored (a concurrent config change waits, then checks these HITs too).
    """
    campaign = Campaign.objects.select_for_update().get(pk=campaign.pk)
    if campaign.status == Campaign.Status.FINISHED:
        raise CampaignStateError("a finished campaign takes no new HITs")
    cleaned = hit_items_clean(
        kind_name=campaign.kind,
        config=campaign.config,
        items=items,
        label=label,
        first_index=first_index,
        owner_client=campaign.owner_client,
        owner_user=campaign.owner_user,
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
    republish_rejected: bool = False,
    callback_url: str = "",
    on_finish_job: dict[str, Any] | None = None,
    **quality: Any,
) -> Campaign:
    """Create a campaign with its HITs, validated by the kind; nothing is stored on error.

    ``callback_url`` (robot clients' campaigns): where ``assignment.submitted`` and
    ``campaign.finished`` are POSTed; refused (``InvalidInput`` naming ``callback_url``)
    when it is not http(s) or points at a private host. ``on_finish_job`` (robot
    clients' campaigns): a robot job ``{"kind", "payload"}`` created for the owner when
    the campaign finishes (:mod:`crowdplatform.core.jobspec`). ``quality`` takes the fields of
    :data:`hits.models.QUALITY_FIELDS` (gold share and feedback, the spam rule, dynamic
    overlap); the model's defaults apply to the others.
    """
    unknown = set(quality) - set(QUALITY_FIELDS)
    if unknown:
        raise TypeError(f"campaign_create takes no {', '.join(sorted(unknown))}")
    if (owner_user is None) == (owner_client is None):
        raise ValueError("a campaign has exactly one owner: a requester or a robot client")
    callback_url = (callback_url or "").strip()
    if callback_url:
        try:
            http.url_check(callback_url, field="callback_url")
        except http.UrlRejected as exc:
            raise InvalidInput(str(exc), field="callback_url") from None
    job_spec = job_spec_check(on_finish_job, field="on_finish_job")
    if job_spec is not None and owner_client is None:
        raise InvalidInput(
            "Only a robot client's campaign dispatches a job.", field="on_finish_job"
        )
    cleaned_config = kind_config_clean(kind_name=kind, config=config)
    cleaned_items = hit_items_clean(
        kind_name=kind,
        config=cleaned_config,
        items=items or [],
        owner_client=owner_client,
        owner_user=owner_user,
    )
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
        republish_rejected=republish_rejected,
        callback_url=callback_url,
        on_finish_job=job_spec,
        **quality,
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


@transaction.atomic
def campaign_finish(*, campaign: Campaign) -> bool:
    """Any status -> finished (for good: no new accepts; submitted work can be reviewed).

    The one call that finishes it creates the ``campaign.finished`` delivery.
    """
    updated = (
        Campaign.objects.filter(pk=campaign.pk)
        .exclude(status=Campaign.Status.FINISHED)
        .update(status=Campaign.Status.FINISHED)
    )
    if updated != 1:
        return False
    events.on_finished(campaign=Campaign.objects.get(pk=campaign.pk))
    return True


def campaigns_finish_expired(*, now=None, batch: int = 500) -> int:
    """Published or paused campaigns whose lifetime is over become finished (idempotent).

    Each batch is locked, finished and told (``campaign.finished``) in one transaction.
    """
    now = now or timezone.now()
    open_statuses = [Campaign.Status.PUBLISHED, Campaign.Status.PAUSED]
    finished = 0
    while True:
        with transaction.atomic():
            ids = list(
                Campaign.objects.select_for_update(skip_locked=True)
                .filter(status__in=open_statuses, expires_at__lte=now)
                .order_by("pk")
                .values_list("pk", flat=True)[:batch]
            )
            if not ids:
                return finished
            finished += Campaign.objects.filter(pk__in=ids, status__in=open_statuses).update(
                status=Campaign.Status.FINISHED
            )
            told = Campaign.objects.filter(pk__in=ids, owner_client__isnull=False).filter(
                ~Q(callback_url="") | Q(on_finish_job__isnull=False)
            )
            for campaign in told.select_related("owner_client"):
                events.on_finished(campaign=campaign)
