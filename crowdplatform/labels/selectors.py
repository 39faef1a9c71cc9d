"""Reads with rules: what a robot client may see, label statistics, what a game shows.

Visibility
    A robot client sees platform attribute groups and its own; its own images (those it
    uploaded), its own label requests. Anything else is "not found".

Statistics (seed 001 §3, §4.2)
    ``wilson_95`` is the Wilson interval of the winning attribute's share
    (:func:`crowdplatform.quality.wilson.wilson_interval`, z = 1.96). ``eta_seconds`` is
    :func:`tilegame.matching_rate.eta_seconds` of the matches still needed
    (:func:`crowdplatform.quality.majority.matches_needed`, optimistic) at the group's
    current numbers of active players ``p`` and open requests ``l``, with ``a_g`` =
    ``TILEGAME_ATTRIBUTES_PER_GAME`` (default 5, the paper's), ``a_t`` and the
    super-category sizes of the group, and the latest live estimate of ``c_m``
    (:class:`~tilegame.models.RateEstimate`, else the paper's 0.0241 s⁻¹).
    A player is *active* in a group when, within the last ``LABELS_ACTIVE_MINUTES``
    (default 5), they recorded a match there or have an active game session of the group
    touched (``last_activity_at``) in that time.
"""

from __future__ import annotations

import random
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta

import numpy as np
from django.conf import settings
from django.core.cache import cache
from django.db.models import Count, ExpressionWrapper, F, IntegerField, Q, QuerySet, Value
from django.db.models.functions import Greatest
from django.utils import timezone

from crowdplatform.accounts.models import RobotClient
from crowdplatform.labels import activity, matching_rate
from crowdplatform.labels.models import Attribute, AttributeGroup, Label, Match, RateEstimate
from crowdplatform.media.models import Image
from crowdplatform.quality import overlap
from crowdplatform.quality.majority import matches_needed
from crowdplatform.quality.wilson import Z_95, wilson_interval

CM_CACHE_KEY = "tilegame:c_m"
REQUEST_STATUSES = (Label.Status.REQUEST, Label.Status.ACCEPTED, Label.Status.WITHDRAWN)


def attributes_per_game() -> int:
    """``a_g``: attributes sampled into each game instance (the game uses the same)."""
    return int(settings.TILEGAME_ATTRIBUTES_PER_GAME)


def active_minutes() -> float:
    return float(settings.LABELS_ACTIVE_MINUTES)


# --- visibility --------------------------------------------------------------------------


def attribute_groups_visible(*, client: RobotClient | None) -> QuerySet[AttributeGroup]:
    """Platform groups, plus the client's own."""
    q = Q(owner__isnull=True)
    if client is not None:
        q |= Q(owner=client)
    return (
        AttributeGroup.objects.filter(q)
        .select_related("owner")
        .prefetch_related("attributes")
        .order_by("name", "id")
    )


def attribute_group_resolve(*, client: RobotClient | None, ref: int | str) -> AttributeGroup | None:
    """A visible group by id (digits) or by name; by name the client's own group wins."""
    groups = attribute_groups_visible(client=client)
    text = str(ref).strip()
    if text.isascii() and text.isdigit():  # "²".isdigit() is true, int("²") fails
        return groups.filter(pk=int(text)).first()
    own = groups.filter(name=text, owner=client).first() if client is not None else None
    return own or groups.filter(name=text, owner__isnull=True).first()


def images_of_client(*, client: RobotClient) -> QuerySet[Image]:
    return Image.objects.filter(uploads__client=client).order_by("-id")


def image_of_client(*, client: RobotClient, image_id: int) -> Image | None:
    return images_of_client(client=client).filter(pk=image_id).first()


def label_requests_of_client(
    *,
    client: RobotClient,
    status: str | None = None,
    group: AttributeGroup | None = None,
) -> QuerySet[Label]:
    """The client's label requests (ground truth it uploaded is not a request)."""
    qs = Label.objects.filter(owner=client, status__in=REQUEST_STATUSES)
    if status:
        qs = qs.filter(status=status)
    if group is not None:
        qs = qs.filter(group=group)
    return (
        qs.select_related("group", "attribute", "image")
        .prefetch_related("hints", "attribute_counts__attribute")
        .order_by("-created_at", "-id")
    )


def ground_truth_of_group(*, group: AttributeGroup) -> QuerySet[Label]:
    return (
        Label.objects.filter(group=group, status=Label.Status.GROUND_TRUTH)
        .select_related("attribute", "image")
        .order_by("-created_at", "-id")
    )


# --- statistics --------------------------------------------------------------------------


def label_counts(label: Label) -> dict[str, int]:
    """Matches per attribute name (uses prefetched ``attribute_counts`` when present)."""
    if "attribute_counts" in getattr(label, "_prefetched_objects_cache", {}):
        rows = label.attribute_counts.all()
    else:
        rows = label.attribute_counts.select_related("attribute")
    return {row.attribute.name: row.count for row in rows if row.count}


def label_wilson_95(label: Label, counts: dict[str, int] | None = None) -> list[float]:
    """Wilson 95 % interval of the winning attribute's share of the label's matches."""
    counts = label_counts(label) if counts is None else counts
    total = sum(counts.values())
    top = max(counts.values(), default=0)
    low, high = wilson_interval(top, total, Z_95)
    return [low, high]


def current_cm() -> float:
    """The matching constant in use: the newest live estimate, else the paper's."""
    value = cache.get(CM_CACHE_KEY)
    if value is None:
        latest = RateEstimate.objects.order_by("-computed_at", "-id").first()
        value = latest.c_m if latest is not None else matching_rate.PAPER_CM
        cache.set(CM_CACHE_KEY, value, 60)
    return float(value)


def active_player_ids(
    *, group: AttributeGroup, since: datetime, until: datetime | None = None
) -> set[int]:
    """Players of a group with a match, or active in a registered source, in [since, until)."""
    matches = Match.objects.filter(label__group=group, created_at__gte=since)
    if until is not None:
        matches = matches.filter(created_at__lt=until)
    ids = set(matches.values_list("player_id", flat=True).distinct())
    return ids | activity.player_ids(group_id=group.pk, since=since, until=until)


def active_players(*, group: AttributeGroup, now: datetime | None = None) -> int:
    now = now or timezone.now()
    return len(active_player_ids(group=group, since=now - timedelta(minutes=active_minutes())))


@dataclass(frozen=True)
class GroupRate:
    """What eq. 1 needs about a group right now."""

    players: int
    open_requests: int
    a_g: int
    a_t: int
    sizes: tuple[int, ...]
    c_m: float


def group_rate(*, group: AttributeGroup, now: datetime | None = None) -> GroupRate:
    supercategories = [a.supercategory for a in group.attributes.all()]
    return GroupRate(
        players=active_players(group=group, now=now),
        open_requests=Label.objects.filter(group=group, status=Label.Status.REQUEST).count(),
        a_g=attributes_per_game(),
        a_t=max(len(supercategories), 1),
        sizes=tuple(matching_rate.supercategory_sizes(supercategories) or [1]),
        c_m=current_cm(),
    )


def label_eta_seconds(
    label: Label, counts: dict[str, int] | None = None, rate: GroupRate | None = None
) -> float | None:
    """Predicted seconds until the label is accepted; None when it cannot be predicted.

    ``0.0`` for an accepted label, ``None`` for a withdrawn one, for nobody playing, or
    when no number of matches can reach the threshold any more.
    """
    if label.status in Label.KNOWN:
        return 0.0
    if label.status != Label.Status.REQUEST:
        return None
    counts = label_counts(label) if counts is None else counts
    need = matches_needed(counts, label.min_matches, label.accept_confidence)
    if need is None:
        return None
    rate = rate or group_rate(group=label.group)
    if rate.a_t < 1 or sum(rate.sizes) != rate.a_t:
        return None
    # eq. 1 assumes each game draws its k requests uniformly: a label is in a game with
    # probability min(1, k / l). Games draw by need, so this label's probability is its
    # inclusion probability pi; it fares as if among l * min(1, k / l) / pi labels (= l
    # when all weigh the same, or when there are fewer requests than slots).
    labels = float(rate.open_requests)
    share = draw_share(label.group, label)
    k = int(settings.TILEGAME_REQUESTS_PER_GAME)
    if share is not None and k > 0 and labels > 0:
        if share <= 0:
            return None
        labels = labels * min(1.0, k / labels) / share
    return matching_rate.eta_seconds(
        need, rate.c_m, rate.players, labels, rate.a_g, rate.a_t, rate.sizes
    )


# --- live calibration of c_m -------------------------------------------------------------


def observation_windows(
    *, now: datetime | None = None, minutes: float | None = None, count: int | None = None
) -> list[matching_rate.Window]:
    """Observed windows of play, one per group and time slice, for :func:`estimate_cm`.

    For each of the last ``count`` slices of ``minutes`` (``LABELS_CM_WINDOWS``,
    default 12, × ``LABELS_CM_WINDOW_MINUTES``, default 5) and each group: the matches
    its requests received in the slice, the players active in it (a match, or a session
    open and touched in it), and the requests open at some time in it. Counting everyone
    seen during a slice over-states the averages eq. 1 wants a little; short slices keep
    that small. Slices with no player or no open request carry no information and are
    left out.
    """
    now = now or timezone.now()
    minutes = minutes or float(settings.LABELS_CM_WINDOW_MINUTES)
    count = count or int(settings.LABELS_CM_WINDOWS)
    start_all = now - timedelta(minutes=minutes * count)
    a_g = attributes_per_game()
    windows: list[matching_rate.Window] = []
    groups = AttributeGroup.objects.filter(
        Q(labels__match_set__created_at__gte=start_all)
        | Q(pk__in=activity.group_ids(since=start_all))
    ).distinct()
    for group in groups.prefetch_related("attributes"):
        supercategories = [a.supercategory for a in group.attributes.all()]
        if not supercategories:
            continue
        sizes = tuple(matching_rate.supercategory_sizes(supercategories))
        for k in range(count):
            start = start_all + timedelta(minutes=minutes * k)
            end = start + timedelta(minutes=minutes)
            players = len(active_player_ids(group=group, since=start, until=end))
            labels = (
                Label.objects.filter(group=group, status__in=REQUEST_STATUSES, created_at__lt=end)
                .filter(Q(accepted_at__isnull=True) | Q(accepted_at__gte=start))
                .filter(Q(withdrawn_at__isnull=True) | Q(withdrawn_at__gte=start))
                .count()
            )
            if players == 0 or labels == 0:
                continue
            matches = Match.objects.filter(
                label__group=group, created_at__gte=start, created_at__lt=end
            ).count()
            windows.append(
                matching_rate.Window(
                    matches=matches,
                    players=players,
                    labels=labels,
                    duration=minutes * 60.0,
                    a_g=a_g,
                    a_t=len(supercategories),
                    sizes=sizes,
                )
            )
    return windows


# --- what a game shows -------------------------------------------------------------------


def playable_attributes(*, group: AttributeGroup, min_per_attribute: int = 1) -> list[Attribute]:
    """Attributes of the group with at least ``min_per_attribute`` known labels
    (:func:`labels_usable_as_known`)."""
    return list(
        group.attributes.annotate(
            known=Count("labels", filter=known_label_q("labels__") & Q(labels__group=group))
        )
        .filter(known__gte=min_per_attribute)
        .order_by("name")
    )


def ground_truth_for_game(
    group: AttributeGroup,
    attributes: Iterable[Attribute],
    per_attribute: int,
    *,
    rng: random.Random | None = None,
) -> dict[Attribute, list[Label]]:
    """Up to ``per_attribute`` known labels (ground truth, or accepted and confirmed:
    :func:`labels_usable_as_known`) per attribute.

    Sampled uniformly at random (pass ``rng`` for a reproducible pick); an attribute with
    fewer known labels gets all it has. Labels come with ``image`` loaded.
    """
    rng = rng or random.SystemRandom()
    chosen = [a for a in attributes if a.group_id == group.pk]
    out: dict[Attribute, list[Label]] = {}
    for attribute in chosen:
        ids = list(
            labels_usable_as_known(group).filter(attribute=attribute).values_list("pk", flat=True)
        )
        pick = rng.sample(ids, min(per_attribute, len(ids)))
        labels = Label.objects.filter(pk__in=pick).select_related("image", "attribute")
        by_id = {label.pk: label for label in labels}
        out[attribute] = [by_id[i] for i in pick if i in by_id]
    return out


def _open_requests(
    group: AttributeGroup, attribute_ids: Sequence[int] | None, exclude_ids: Iterable[int] = ()
) -> QuerySet[Label]:
    qs = Label.objects.filter(group=group, status=Label.Status.REQUEST).exclude(
        pk__in=list(exclude_ids)
    )
    qs = qs.annotate(hint_count=Count("hints", distinct=True))
    if attribute_ids is not None:
        qs = qs.annotate(
            hint_fit=Count("hints", filter=Q(hints__in=attribute_ids), distinct=True)
        ).filter(Q(hint_count=0) | Q(hint_fit__gt=0))
    return qs.annotate(
        short=Greatest(
            ExpressionWrapper(F("min_matches") - F("matches"), output_field=IntegerField()),
            Value(0),
        )
    )


def request_need(labels: Sequence[Label], *, now: datetime | None = None) -> list[float]:
    """The draw weight of each open request (``quality.overlap.request_weights``): matches
    still short, age, hint fit. A request past ``min_matches`` but not yet confident keeps
    a small weight (short counts as 1): it gets more answers without hogging slots."""
    now = now or timezone.now()
    short = [max(int(getattr(label, "short", 0)), 1) for label in labels]
    age = [max((now - label.created_at).total_seconds(), 0.0) for label in labels]
    fit = []
    for label in labels:
        hints = int(getattr(label, "hint_count", 0) or 0)
        fit.append(1.0 if hints == 0 else float(getattr(label, "hint_fit", hints)) / hints)
    return [float(w) for w in overlap.request_weights(short, age, fit)]


#: Open requests considered for one game's draw (the most needed first).
REQUEST_DRAW_POOL = 500


def open_requests_for_game(
    group: AttributeGroup,
    attributes: Sequence[Attribute],
    n: int,
    *,
    exclude_ids: Iterable[int] = (),
    rng: random.Random | None = None,
) -> list[Label]:
    """Up to ``n`` open requests of the group to mix into a game with ``attributes``.

    Never withdrawn or accepted ones. A request whose hints (permissible attributes) do
    not include any of the game's attributes is left out: no match could count for it.

    With ``rng`` (the game passes one) the requests are **drawn at random, weighted by
    need** (:func:`request_need`) without replacement, so players do not all see the same
    top requests; the ETA assumes the same draw (:func:`label_eta_seconds`). Without it,
    the order of preference: hints that fit, then closest to acceptance, then the oldest.
    """
    attribute_ids = [a.pk for a in attributes]
    qs = _open_requests(group, attribute_ids, exclude_ids).order_by(
        "-hint_fit", "short", "created_at", "id"
    )
    if rng is None:
        return list(qs.select_related("image")[: max(n, 0)])
    pool = list(qs.select_related("image")[:REQUEST_DRAW_POOL])
    if not pool or n <= 0:
        return []
    picked = overlap.sample_requests(
        request_need(pool), min(n, len(pool)), np.random.default_rng(rng.getrandbits(64))
    )
    return [pool[int(i)] for i in picked]


def draw_share(group: AttributeGroup, label: Label) -> float | None:
    """P(``label`` is among the requests a game of ``group`` draws), under the weighted
    draw; cached per group for a minute. None when the label is not open."""
    key = f"labels:draw-share:{group.pk}"
    shares = cache.get(key)
    if shares is None:
        pool = list(
            _open_requests(group, None).order_by("short", "created_at", "id")[:REQUEST_DRAW_POOL]
        )
        k = int(settings.TILEGAME_REQUESTS_PER_GAME)
        shares = {}
        if pool and k > 0:
            pi = overlap.inclusion_probabilities(request_need(pool), min(k, len(pool)))
            shares = {label.pk: float(p) for label, p in zip(pool, pi, strict=True)}
        cache.set(key, shares, 60)
    return shares.get(label.pk)


def label_decision_public(label: Label) -> dict:
    """``Label.decision`` as a robot client sees it: players numbered 1, 2, … in the
    order they first matched (no account ids), probation matches only counted."""
    data = dict(label.decision or {})
    if not data:
        return {}
    order: dict[object, int] = {}
    evidence = []
    for entry in data.get("evidence", []):
        number = order.setdefault(entry.get("player"), len(order) + 1)
        evidence.append({**entry, "player": number})
    data["evidence"] = evidence
    data["not_counted"] = len(data.get("not_counted", []))
    return {k: data[k] for k in _PUBLIC_DECISION if k in data}


_PUBLIC_DECISION = (
    "rule",
    "acceptance",
    "accepted",
    "reason",
    "attribute",
    "confidence",
    "players",
    "matches",
    "posterior",
    "evidence",
    "not_counted",
)


def labels_usable_as_known(group: AttributeGroup | None = None) -> QuerySet[Label]:
    """Labels a game may show as known tiles or use as honeypots: ground truth, and
    accepted crowd labels once confirmed (``confirmed_at``: by a requester, or a second
    acceptance round), so that one bad acceptance cannot teach the wrong answer."""
    qs = Label.objects.filter(
        Q(status=Label.Status.GROUND_TRUTH)
        | Q(status=Label.Status.ACCEPTED, confirmed_at__isnull=False)
    )
    return qs if group is None else qs.filter(group=group)


def known_label_q(prefix: str = "") -> Q:
    """:func:`labels_usable_as_known` as a ``Q`` on a relation (``prefix``, e.g.
    ``"labels__"``)."""
    return Q(**{f"{prefix}status": Label.Status.GROUND_TRUTH}) | Q(
        **{f"{prefix}status": Label.Status.ACCEPTED, f"{prefix}confirmed_at__isnull": False}
    )
