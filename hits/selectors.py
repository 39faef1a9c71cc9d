"""Reads with rules: what a worker may see and do next, progress, earnings, ownership."""

from __future__ import annotations

from dataclasses import dataclass
from decimal import Decimal
from typing import Any

from django.db.models import (
    Count,
    Exists,
    F,
    IntegerField,
    Min,
    OuterRef,
    Q,
    QuerySet,
    Subquery,
    Sum,
)
from django.db.models.functions import Coalesce
from django.utils import timezone

from .models import (
    HIT,
    LIVE_STATUSES,
    Assignment,
    Campaign,
    LedgerEntry,
    QualificationType,
    WorkerBlock,
)
from .qualifications import WorkerRecord, describe, unmet_requirements, worker_record

S = Assignment.Status


def _not_blocking(worker: Any) -> Q:
    """Campaigns whose owner has not blocked this worker."""
    blocks = WorkerBlock.objects.filter(worker=worker)
    by_user = blocks.filter(requester_user=OuterRef("owner_user"))
    by_client = blocks.filter(requester_client=OuterRef("owner_client"))
    return ~Q(Exists(by_user)) & ~Q(Exists(by_client))


def campaigns_open(*, now=None) -> QuerySet[Campaign]:
    now = now or timezone.now()
    return Campaign.objects.filter(status=Campaign.Status.PUBLISHED).filter(
        Q(expires_at__isnull=True) | Q(expires_at__gt=now)
    )


def _live_count(statuses: tuple[str, ...]) -> Subquery:
    return Subquery(
        Assignment.objects.filter(hit=OuterRef("pk"), status__in=statuses)
        .order_by()
        .values("hit")
        .annotate(n=Count("pk"))
        .values("n"),
        output_field=IntegerField(),
    )


def hits_open_for(*, worker: Any, campaigns: QuerySet[Campaign] | None = None) -> QuerySet[HIT]:
    """HITs of open campaigns with a free slot that this worker has never touched.

    Qualification requirements and blocks are checked separately (campaign level).
    """
    campaigns = campaigns if campaigns is not None else campaigns_open()
    mine = Assignment.objects.filter(hit=OuterRef("pk"), worker=worker)
    live_all = _live_count(LIVE_STATUSES)
    live_not_rejected = _live_count(tuple(s for s in LIVE_STATUSES if s != S.REJECTED))
    return (
        HIT.objects.filter(campaign__in=campaigns)
        .annotate(
            live=Coalesce(live_all, 0), live_nr=Coalesce(live_not_rejected, 0), mine=Exists(mine)
        )
        .filter(mine=False)
        .filter(
            Q(is_gold=True)
            | Q(campaign__republish_rejected=False, live__lt=F("campaign__assignments_per_hit"))
            | Q(campaign__republish_rejected=True, live_nr__lt=F("campaign__assignments_per_hit"))
        )
    )


@dataclass
class CampaignOffer:
    """One row of the worker's HIT list."""

    campaign: Campaign
    available: int
    requester: str
    #: The HIT the Preview button shows: the one :func:`hit_next_for` would give.
    preview_hit_id: int | None = None


def requester_name(campaign: Campaign) -> str:
    if campaign.owner_client_id:
        return f"robot {campaign.owner_client.name}"
    owner = campaign.owner_user
    profile = getattr(owner, "profile", None)
    return (profile.display_name if profile and profile.display_name else None) or str(owner)


def campaigns_available_for(*, worker: Any) -> list[CampaignOffer]:
    """Open campaigns the worker may work on, with the number of HITs left for them.

    Blocked workers do not see the blocking requester's campaigns; workers who do not
    meet a campaign's qualification requirements do not see it either.
    """
    record = worker_record(worker=worker)
    campaigns = (
        campaigns_open()
        .filter(_not_blocking(worker))
        .select_related("owner_user__profile", "owner_client")
        .prefetch_related("requirements__qualification_type")
    )
    eligible = [c for c in campaigns if not unmet_requirements(campaign=c, record=record)]
    if not eligible:
        return []
    rows = (
        hits_open_for(
            worker=worker, campaigns=Campaign.objects.filter(pk__in=[c.pk for c in eligible])
        )
        .order_by()
        .values("campaign")
        .annotate(
            n=Count("pk"),
            first_plain=Min("pk", filter=Q(is_gold=False)),
            first_gold=Min("pk", filter=Q(is_gold=True)),
        )
        .values_list("campaign", "n", "first_plain", "first_gold")
    )
    # one query for every campaign's count and preview HIT (hit_next_for's order:
    # the oldest plain HIT, else the oldest gold one)
    open_hits = {campaign: (n, plain or gold) for campaign, n, plain, gold in rows}
    return [
        CampaignOffer(
            campaign=c,
            available=open_hits[c.pk][0],
            requester=requester_name(c),
            preview_hit_id=open_hits[c.pk][1],
        )
        for c in eligible
        if c.pk in open_hits
    ]


def campaigns_locked_for(
    *, worker: Any
) -> list[tuple[Campaign, list[str], list[QualificationType]]]:
    """Open campaigns hidden from the worker only by qualification requirements, with what is
    missing and which tests would unlock them (so the list can point to the tests)."""
    record: WorkerRecord = worker_record(worker=worker)
    out = []
    campaigns = (
        campaigns_open()
        .filter(_not_blocking(worker))
        .prefetch_related("requirements__qualification_type")
    )
    for campaign in campaigns:
        unmet = unmet_requirements(campaign=campaign, record=record)
        if unmet:
            tests = [
                r.qualification_type
                for r in unmet
                if r.qualification_type is not None and r.qualification_type.is_active
            ]
            out.append((campaign, [describe(r) for r in unmet], tests))
    return out


def hit_next_for(*, worker: Any, campaign: Campaign) -> HIT | None:
    """The next HIT of this campaign the worker may accept (oldest first), or None."""
    return (
        hits_open_for(worker=worker, campaigns=Campaign.objects.filter(pk=campaign.pk))
        .order_by("is_gold", "id")
        .first()
    )


def assignment_active_of(*, worker: Any, hit: HIT) -> Assignment | None:
    return Assignment.objects.filter(worker=worker, hit=hit, status=S.ACCEPTED).first()


def assignments_of_worker(*, worker: Any) -> QuerySet[Assignment]:
    return Assignment.objects.filter(worker=worker).select_related("hit__campaign")


@dataclass(frozen=True)
class Earnings:
    rewards: Decimal
    bonuses: Decimal

    @property
    def total(self) -> Decimal:
        return self.rewards + self.bonuses


def earnings_of(*, worker: Any) -> Earnings:
    sums = LedgerEntry.objects.filter(worker=worker).aggregate(
        rewards=Sum("amount", filter=Q(kind=LedgerEntry.Kind.REWARD)),
        bonuses=Sum("amount", filter=Q(kind=LedgerEntry.Kind.BONUS)),
    )
    cent = Decimal("0.01")
    return Earnings(
        rewards=Decimal(sums["rewards"] or 0).quantize(cent),
        bonuses=Decimal(sums["bonuses"] or 0).quantize(cent),
    )


def earnings_by_assignment(*, worker: Any) -> dict[int, Decimal]:
    rows = (
        LedgerEntry.objects.filter(worker=worker)
        .order_by()
        .values("assignment")
        .annotate(total=Sum("amount"))
        .values_list("assignment", "total")
    )
    return {pk: Decimal(total).quantize(Decimal("0.01")) for pk, total in rows}


def campaigns_with_progress(queryset: QuerySet[Campaign]) -> QuerySet[Campaign]:
    """Annotate ``n_hits`` (non-gold), ``n_approved``, ``n_submitted``, ``n_accepted``,
    ``n_rejected`` (assignments on non-gold HITs)."""
    regular = Q(hits__is_gold=False)

    def count(status: str) -> Count:
        return Count("hits__assignments", filter=regular & Q(hits__assignments__status=status))

    return queryset.annotate(
        n_hits=Count("hits", filter=regular, distinct=True),
        n_gold=Count("hits", filter=Q(hits__is_gold=True), distinct=True),
        n_approved=count(S.APPROVED),
        n_submitted=count(S.SUBMITTED),
        n_accepted=count(S.ACCEPTED),
        n_rejected=count(S.REJECTED),
    )


def progress_of(campaign: Campaign) -> dict[str, int]:
    """Progress of an annotated campaign (see :func:`campaigns_with_progress`)."""
    if not hasattr(campaign, "n_hits"):
        campaign = campaigns_with_progress(Campaign.objects.filter(pk=campaign.pk)).get()
    needed = campaign.n_hits * campaign.assignments_per_hit
    return {
        "hits": campaign.n_hits,
        "needed": needed,
        "approved": campaign.n_approved,
        "submitted": campaign.n_submitted,
        "accepted": campaign.n_accepted,
        "rejected": campaign.n_rejected,
        "percent_done": round(100 * campaign.n_approved / needed) if needed else 0,
    }


def campaigns_of_client(*, client: Any) -> QuerySet[Campaign]:
    return Campaign.objects.filter(owner_client=client)


def owned_by_requester(user: Any, prefix: str = "") -> Q:
    """What a requester manages in the admin: rows of their campaigns and of their robots'
    campaigns (``prefix`` is the path to the owner fields, e.g. ``"hit__campaign__"``); a
    superuser sees everything."""
    if user.is_superuser:
        return Q()
    return Q(**{f"{prefix}owner_user": user}) | Q(**{f"{prefix}owner_client__owner": user})
