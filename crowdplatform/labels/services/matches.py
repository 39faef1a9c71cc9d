"""Recording matches and aggregating them into labels (seed 001 §2.1).

:func:`match_record` is THE service the game calls for every match a verified Proof of
Play yields. In one transaction it

1. locks the label row (``select_for_update``): every writer of a label's counts holds
   this lock, so concurrent matches are never lost or double-counted;
2. stores the :class:`~tilegame.models.Match` unless the same ``(game_session,
   dedupe_key)`` exists (then nothing changes: resubmission is idempotent);
3. bumps the attribute's :class:`~tilegame.models.LabelAttributeCount` with ``F()``;
4. recomputes the label: ``attribute`` = the most common match, ``confidence`` = its
   share, ``matches`` = the total (:func:`crowdplatform.quality.majority.majority`;
   ties go to the lexicographically smallest attribute name);
5. accepts the label when ``matches >= min_matches`` and ``confidence >=
   accept_confidence``, both inclusive and compared exactly
   (:func:`crowdplatform.quality.majority.acceptance`; a tie for first place is never
   accepted), sets ``accepted_at`` and creates the one ``label.accepted`` webhook
   delivery, sent by Celery after the commit.

Matches are counted only while the label is an open request: for an accepted,
withdrawn or ground-truth label nothing is stored (reason ``closed``). A match to an
attribute outside the request's hints is not counted either (``not_permitted``).
``LABELS_MAX_MATCHES_PER_PLAYER`` (default: no limit, as in the paper) caps how many
matches of one label one player may contribute (``capped``).

Callers that record several matches in one transaction should call it in ascending
label id order, so that two transactions never wait on each other's locks (deadlock).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from django.conf import settings
from django.core.exceptions import ValidationError
from django.db import IntegrityError, transaction
from django.db.models import F
from django.utils import timezone

from crowdplatform.labels.events import delivery_for_acceptance
from crowdplatform.labels.models import Attribute, Label, LabelAttributeCount, Match
from crowdplatform.quality.majority import acceptance, majority

RECORDED = "recorded"
DUPLICATE = "duplicate"
CLOSED = "closed"
NOT_PERMITTED = "not_permitted"
CAPPED = "capped"


@dataclass(frozen=True)
class MatchOutcome:
    """What :func:`match_record` did.

    Attributes
    ----------
    recorded : bool
        A new match was stored and counted.
    reason : str
        ``recorded``, ``duplicate``, ``closed``, ``not_permitted`` or ``capped``.
    label : Label
        The label as it is after the call.
    match : Match or None
        The stored match (the existing one for a duplicate).
    accepted : bool
        This call accepted the label.
    """

    recorded: bool
    reason: str
    label: Label
    match: Match | None = None
    accepted: bool = False


def _cap() -> int | None:
    value = settings.LABELS_MAX_MATCHES_PER_PLAYER
    return int(value) if value else None


class SessionLike(Protocol):
    pk: int
    attribute_group_id: int
    player_id: int


@transaction.atomic
def match_record(
    *,
    label: Label | int,
    attribute: Attribute,
    player,
    game_session: SessionLike,
    dedupe_key: str,
) -> MatchOutcome:
    """Record that ``player``, in ``game_session``, matched ``label`` with ``attribute``.

    Parameters
    ----------
    label : Label or int
        The request (or its id).
    attribute : Attribute
        The common attribute of the chain's known tiles; must belong to the label's group.
    player : User
        The session's player.
    game_session : a game session (``pk``, ``attribute_group_id``, ``player_id``)
        The session the match was played in; its group must be the label's.
    dedupe_key : str
        Unique within the session (e.g. the index of the chain action in the proof);
        at most 64 characters.

    Raises
    ------
    ValidationError
        If the attribute, session or player does not fit the label (a bug in the caller
        or a forged request, never a player's mistake).
    """
    label_id = label.pk if isinstance(label, Label) else int(label)
    # FOR NO KEY UPDATE: the row is only counted on; inserts that reference it (tiles,
    # matches) take FOR KEY SHARE, which this lock does not block (no deadlock with them).
    locked = (
        Label.objects.select_for_update(of=("self",), no_key=True)
        .select_related("owner")
        .get(pk=label_id)
    )
    key = str(dedupe_key)
    if not key or len(key) > 64:
        raise ValidationError({"dedupe_key": ["Give 1 to 64 characters."]})
    if attribute.group_id != locked.group_id:
        raise ValidationError({"attribute": ["The attribute is not of the label's group."]})
    if game_session.attribute_group_id != locked.group_id:
        raise ValidationError({"game_session": ["The session plays another attribute group."]})
    if game_session.player_id != player.pk:
        raise ValidationError({"player": ["The session belongs to another player."]})

    existing = Match.objects.filter(session_ref=game_session.pk, dedupe_key=key).first()
    if existing is not None:
        return MatchOutcome(False, DUPLICATE, locked, existing)
    if locked.status != Label.Status.REQUEST:
        return MatchOutcome(False, CLOSED, locked)
    hint_ids = set(locked.hints.values_list("pk", flat=True))
    if hint_ids and attribute.pk not in hint_ids:
        return MatchOutcome(False, NOT_PERMITTED, locked)
    cap = _cap()
    if cap is not None and Match.objects.filter(label=locked, player=player).count() >= cap:
        return MatchOutcome(False, CAPPED, locked)

    try:
        with transaction.atomic():
            match = Match.objects.create(
                label=locked,
                attribute=attribute,
                player=player,
                session_ref=game_session.pk,
                dedupe_key=key,
            )
    except IntegrityError:  # the same key for another label, recorded concurrently
        existing = Match.objects.get(session_ref=game_session.pk, dedupe_key=key)
        return MatchOutcome(False, DUPLICATE, locked, existing)

    bumped = LabelAttributeCount.objects.filter(label=locked, attribute=attribute).update(
        count=F("count") + 1
    )
    if not bumped:
        LabelAttributeCount.objects.create(label=locked, attribute=attribute, count=1)
    rows = LabelAttributeCount.objects.filter(label=locked).values_list("attribute__name", "count")
    counts: dict[str, int] = dict(rows)
    result = majority(counts)
    locked.matches = result.total
    locked.confidence = result.confidence
    locked.attribute = (
        Attribute.objects.get(group_id=locked.group_id, name=result.winner)
        if result.winner is not None
        else None
    )
    fields = ["matches", "confidence", "attribute", "updated_at"]
    accepted = acceptance(counts, locked.min_matches, locked.accept_confidence)
    if accepted:
        locked.status = Label.Status.ACCEPTED
        locked.accepted_at = timezone.now()
        fields += ["status", "accepted_at"]
    locked.save(update_fields=fields)
    if accepted:
        delivery_for_acceptance(label=locked)
    return MatchOutcome(True, RECORDED, locked, match, accepted)
