"""Players' skill from the game: Dawid–Skene over matches, honeypots clamped as truths.

:func:`player_skills_refresh` (Celery beat ``tilegame.player_skills_refresh``, every
``LABELS_SKILL_REFRESH_SECONDS``) fits, per attribute group, one
:class:`~crowdplatform.quality.dawid_skene.DawidSkene` over every player × label answer
of the group: the matches of label requests (at most ``LABELS_MAX_MATCHES_PER_PLAYER``
per player and label count, the first ones) and the honeypot matches, whose ground
truth is *known* and clamped in every E-step (seed 002 §II-C). Per player it stores in
:class:`~crowdplatform.accounts.models.WorkerSkill` the confusion matrix of each group,
the accuracy (answer-weighted over groups), the number of answers and the honeypot
counts; :func:`crowdplatform.accounts.services.worker_skill_update` folds HIT gold in
and recomputes the one reliability the label acceptance path reads.

Matches made on probation (weight 0) enter the fit as well: they tell how the player
answers, they only do not count for the label.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from django.conf import settings
from django.db.models import Count, Q

from crowdplatform.accounts.services import worker_skill_update
from crowdplatform.labels.models import Attribute, Match
from crowdplatform.quality.dawid_skene import DawidSkene
from tilegame.models import HoneypotResult


def _group_fit(group_id: int) -> dict[int, dict]:
    """Per player of the group: confusion matrix, accuracy and answers."""
    names = dict(
        Attribute.objects.filter(group_id=group_id).order_by("name").values_list("pk", "name")
    )
    classes = {a: k for k, a in enumerate(names)}
    n_k = len(classes)
    if n_k < 2:
        return {}
    cap = settings.LABELS_MAX_MATCHES_PER_PLAYER
    items: dict[tuple[str, int], int] = {}
    workers: dict[int, int] = {}
    rows: list[tuple[int, int, int]] = []
    used: dict[tuple[int, int], int] = defaultdict(int)
    for player, label, attribute in (
        Match.objects.filter(label__group_id=group_id)
        .order_by("id")
        .values_list("player_id", "label_id", "attribute_id")
    ):
        if cap and used[(player, label)] >= int(cap):
            continue
        used[(player, label)] += 1
        i = items.setdefault(("request", label), len(items))
        rows.append((i, workers.setdefault(player, len(workers)), classes[attribute]))
    known: dict[int, int] = {}
    for player, label, attribute, truth in HoneypotResult.objects.filter(
        label__group_id=group_id
    ).values_list("player_id", "label_id", "attribute_id", "label__attribute_id"):
        if attribute not in classes or truth not in classes:
            continue
        i = items.setdefault(("truth", label), len(items))
        known[i] = classes[truth]
        rows.append((i, workers.setdefault(player, len(workers)), classes[attribute]))
    if not rows:
        return {}
    model = DawidSkene(n_classes=n_k).fit(
        np.asarray(rows, dtype=np.intp),
        n_items=len(items),
        n_workers=len(workers),
        known_labels=known,
    )
    order = list(names.values())
    return {
        player: {
            "classes": order,
            "matrix": np.round(model.confusion_[w], 4).tolist(),
            "accuracy": float(model.worker_accuracy_[w]),
            "answers": int(model.worker_answers_[w]),
        }
        for player, w in workers.items()
    }


def player_skills_refresh() -> int:
    """Refresh every player's game skill; returns the number of players updated."""
    groups = set(Match.objects.values_list("label__group_id", flat=True).distinct())
    groups |= set(HoneypotResult.objects.values_list("label__group_id", flat=True).distinct())
    fits: dict[int, dict[str, dict]] = defaultdict(dict)
    for group_id in sorted(groups):
        for player, fit in _group_fit(group_id).items():
            fits[player][str(group_id)] = fit
    honeypots = {
        row["player_id"]: row
        for row in HoneypotResult.objects.values("player_id").annotate(
            seen=Count("id"), right=Count("id", filter=Q(correct=True))
        )
    }
    players = set(fits) | set(honeypots)
    for player in sorted(players):
        per_group = fits.get(player, {})
        answers = sum(f["answers"] for f in per_group.values())
        accuracy = (
            sum(f["accuracy"] * f["answers"] for f in per_group.values()) / answers
            if answers
            else None
        )
        counts = honeypots.get(player, {"seen": 0, "right": 0})
        worker_skill_update(
            user_id=player,
            honeypots_seen=counts["seen"],
            honeypots_correct=counts["right"],
            game_answers=answers,
            game_accuracy=accuracy,
            confusion=per_group,
        )
    return len(players)
