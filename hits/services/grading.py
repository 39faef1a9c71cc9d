"""Grading campaigns (seed 002 §II-C, §III-F): make one, read its results, and grade the
submissions of another campaign by other workers.

* :func:`grading_campaign_create`: a ``grade`` campaign over a list of items, dealt by
  :func:`crowdplatform.quality.grading.design_grade_sets` into sets of ``set_size`` (4 in
  the seed) so that every item is shown ``repeats`` times (3), never twice in one set. With
  ``groups`` (item -> e.g. the object it is a model of) the sets are made within each group,
  as in the seed (the models of one object are compared with each other).
* :func:`grading_results`: per item the mean grade with its interval and a Bradley-Terry
  strength, the winner of every group, the unusable groups (best mean below the campaign's
  ``unusable_below``, 6 by default), items whose grades disagree, and trivial answers (the
  same grade for everything; left out of the scores).
* :func:`submissions_grading_create` / :func:`submissions_grading_apply`: "any campaign can
  ask for its submissions to be graded by other workers" -- a grade campaign over the
  submitted assignments of a campaign, each drawn by its kind (a build answer is its 9 x 9
  grid; another kind provides ``grade_item(answer, payload)``), and then the originals
  approved or rejected by their mean grade through the usual assignment services. A
  worker's grade of their own submission is not counted.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from datetime import timedelta
from decimal import Decimal
from typing import Any

import numpy as np

from crowdplatform.quality.grading import GradeDesignError, design_grade_sets, grade_verdict
from hits.kinds import KindValidationError, get_kind
from hits.kinds.grade import aggregate_grades, clean_config, clean_item, groups_of
from hits.models import HIT, Assignment, Campaign

from .assignments import assignment_approve, assignment_reject
from .campaigns import HitItem, campaign_create

S = Assignment.Status

#: Campaign fields a grading campaign gets unless the caller gives them.
GRADING_DEFAULTS: dict[str, Any] = {
    "reward": Decimal("0.05"),
    "assignments_per_hit": 1,
    "assignment_duration": timedelta(minutes=15),
    "lifetime": timedelta(days=7),
    "auto_approval_delay": timedelta(days=3),
    "description": "Grade a few items side by side, 1 (bad) to 10 (perfect).",
    "instructions": "The better-looking one must score higher.",
}
#: The prefix of an item id that stands for an assignment (as in ``hits.datasets``).
ASSIGNMENT_PREFIX = "assignment:"


def _clean_items(
    items: Sequence[Mapping[str, Any]], groups: Mapping[str, Any] | None
) -> list[dict[str, Any]]:
    if not isinstance(items, list | tuple) or not items:
        raise KindValidationError({"items": "give a list of items to grade"})
    cleaned: list[dict[str, Any]] = []
    errors: dict[str, Any] = {}
    seen: set[str] = set()
    for i, raw in enumerate(items):
        item = dict(raw) if isinstance(raw, Mapping) else raw
        if isinstance(item, dict) and groups is not None and item.get("id") in groups:
            item["group"] = str(groups[item["id"]])
        try:
            out = clean_item(item, field=f"items[{i}]")
        except KindValidationError as exc:
            errors.update(exc.errors)
            continue
        if out["id"] in seen:
            errors[f"items[{i}].id"] = f"duplicate item id {out['id']!r}"
            continue
        seen.add(out["id"])
        cleaned.append(out)
    if groups is not None:
        unknown = sorted(set(map(str, groups)) - seen)
        if unknown and not errors:
            errors["groups"] = f"{unknown[0]!r} is not an item id"
    if errors:
        raise KindValidationError(dict(list(errors.items())[:20]))
    return cleaned


def _design(
    ids: list[str],
    *,
    set_size: int,
    repeats: int,
    rng: np.random.Generator,
    where: str = "",
) -> list[list[str]]:
    try:
        return design_grade_sets(ids, set_size=set_size, repeats=repeats, random_state=rng)
    except GradeDesignError as exc:
        raise KindValidationError({"set_size": f"{where}{exc}"}) from None


def grading_campaign_create(
    *,
    owner_user: Any = None,
    owner_client: Any = None,
    items: Sequence[Mapping[str, Any]],
    set_size: int = 4,
    repeats: int = 3,
    groups: Mapping[str, Any] | None = None,
    seed: int | None = None,
    within_groups: bool = True,
    unusable_below: float = 6.0,
    source_campaign: int | None = None,
    title: str = "Grade these",
    **campaign_fields: Any,
) -> Campaign:
    """Create a ``grade`` campaign whose HITs are the grade sets of ``items``.

    Parameters
    ----------
    items : sequence of dict
        Grade items ``{"id", "kind": "image"|"animation"|"video"|"grid", "url" | "grid"}``
        (optionally ``"group"``), as in the grade kind's payload.
    set_size : int, default 4
        Items per HIT, 4..10.
    repeats : int, default 3
        Times every item is shown (in different HITs).
    groups : mapping item id -> group, optional
        Overrides the items' ``group``. With ``within_groups`` (default) every set holds
        items of one group only (each group must then fit the design on its own).
    seed : int, optional
        Makes the shuffle reproducible.
    unusable_below : float, default 6
        Stored in the config: a group whose best mean is below it is unusable.
    source_campaign : int, optional
        Stored in the config (see :func:`submissions_grading_create`).
    **campaign_fields
        Passed to :func:`hits.services.campaign_create` (``reward``, ``publish``, ...),
        with :data:`GRADING_DEFAULTS` for what is not given.

    Raises
    ------
    KindValidationError
        Naming ``items[i].<field>``, ``groups`` or ``set_size`` (a design that cannot be
        made, e.g. 5 items shown 3 times in sets of 4; the message lists set sizes that fit).
    """
    cleaned = _clean_items(items, groups)
    by_id = {it["id"]: it for it in cleaned}
    rng = np.random.default_rng(seed)
    grouped: dict[str, list[str]] = {}
    for it in cleaned:
        grouped.setdefault(it.get("group", ""), []).append(it["id"])
    sets: list[list[str]] = []
    if within_groups and len(grouped) > 1:
        for group, ids in grouped.items():
            label = f"group {group!r}: " if group else "items without a group: "
            sets += _design(ids, set_size=set_size, repeats=repeats, rng=rng, where=label)
        sets = [sets[i] for i in rng.permutation(len(sets))]
    else:
        sets = _design(list(by_id), set_size=set_size, repeats=repeats, rng=rng)
    config = clean_config({"unusable_below": unusable_below, "source_campaign": source_campaign})
    fields = {**GRADING_DEFAULTS, **campaign_fields}
    return campaign_create(
        kind="grade",
        title=title,
        config=config,
        items=[HitItem(payload={"items": [by_id[i] for i in s]}) for s in sets],
        owner_user=owner_user,
        owner_client=owner_client,
        **fields,
    )


def _assignment_pk(item_id: str) -> int | None:
    if not item_id.startswith(ASSIGNMENT_PREFIX):
        return None
    tail = item_id[len(ASSIGNMENT_PREFIX) :]
    return int(tail) if tail.isascii() and tail.isdigit() else None


def _without_self_grades(
    answers: Iterable[tuple[Assignment, dict[str, Any]]], authors: Mapping[str, int]
) -> list[tuple[Assignment, dict[str, Any]]]:
    out = []
    for assignment, answer in answers:
        grades = {
            item: g
            for item, g in (answer.get("grades") or {}).items()
            if authors.get(item) != assignment.worker_id
        }
        out.append((assignment, {"grades": grades}))
    return out


def grading_results(
    campaign: Campaign, *, statuses: Sequence[str] = ("submitted", "approved")
) -> dict[str, Any]:
    """The results of a grade campaign over its answers in ``statuses`` (gold HITs left out).

    Returns
    -------
    dict
        ``items``: item id -> ``{"n", "mean", "std", "spread", "low", "high", "bt",
        "shown"}`` (``low``/``high``: 95 % t interval of the mean; ``bt``: Bradley-Terry
        log-strength; ``shown``: times the item is in a HIT); ``winners``: group ->
        ``{"item", "score", "unusable"}``; ``unusable``: groups whose best mean is below
        the campaign's ``unusable_below``; ``disagree``: items whose grades spread more
        than 4, widest first; ``trivial``: ``[{"assignment", "worker", "reason"}]``;
        ``answers``: answers counted.
    """
    if campaign.kind != "grade":
        raise ValueError(f"{campaign.title!r} is a {campaign.kind} campaign, not a grade campaign")
    config = clean_config(campaign.config)
    payloads = list(
        HIT.objects.filter(campaign=campaign, is_gold=False)
        .order_by("id")
        .values_list("payload", flat=True)
    )
    shown: dict[str, int] = {}
    for payload in payloads:
        for item in payload.get("items", []):
            shown[item["id"]] = shown.get(item["id"], 0) + 1
    assignments = list(
        Assignment.objects.filter(
            hit__campaign=campaign, hit__is_gold=False, status__in=list(statuses)
        )
        .exclude(answer=None)
        .order_by("id")
    )
    pairs = [(a, a.answer) for a in assignments]
    if config["source_campaign"]:
        pairs = _without_self_grades(pairs, _authors(config["source_campaign"], shown))
    result = aggregate_grades(
        [answer for _, answer in pairs],
        groups_of(payloads),
        unusable_below=config["unusable_below"],
    )
    for item_id, row in result["items"].items():
        row["shown"] = shown.get(item_id, 0)
    result["trivial"] = [
        {
            "assignment": pairs[t["answer"]][0].pk,
            "worker": pairs[t["answer"]][0].worker_id,
            "reason": t["reason"],
        }
        for t in result["trivial"]
    ]
    result["answers"] = len(pairs)
    return result


def _authors(source_campaign: int, item_ids: Iterable[str]) -> dict[str, int]:
    """Item id -> the worker of the assignment it stands for (source campaign only)."""
    pks = {pk: item for item in item_ids if (pk := _assignment_pk(item)) is not None}
    rows = Assignment.objects.filter(pk__in=list(pks), hit__campaign_id=source_campaign)
    return {pks[pk]: worker for pk, worker in rows.values_list("pk", "worker_id")}


def grade_item_of(
    kind_name: str, answer: Mapping[str, Any], payload: Mapping[str, Any]
) -> dict[str, Any]:
    """How a submission of ``kind_name`` is shown in a grade HIT (without id and group).

    A build answer is its grid; any other kind must define ``grade_item(answer, payload)``
    returning ``{"kind": "image"|"animation"|"video", "url": ...}`` or ``{"kind": "grid",
    "grid": [...]}``.
    """
    if kind_name == "build":
        return {"kind": "grid", "grid": list(answer["cells"])}
    hook = getattr(get_kind(kind_name), "grade_item", None)
    if not callable(hook):
        raise KindValidationError(
            {"kind": f"submissions of the {kind_name} kind cannot be drawn for grading"}
        )
    return dict(hook(answer, payload))


def _fit(n: int, repeats: int) -> tuple[int, int]:
    """The smallest extra repeats, then the smallest set size 4..10, that deal ``n`` items."""
    for r in range(repeats, repeats + 4):
        for k in range(4, min(10, n) + 1):
            if (n * r) % k == 0:
                return k, r
    raise KindValidationError({"items": f"{n} submissions cannot be dealt into sets of 4 to 10"})


def submissions_grading_create(
    campaign: Campaign,
    *,
    set_size: int | None = None,
    repeats: int = 3,
    seed: int | None = None,
    title: str | None = None,
    **campaign_fields: Any,
) -> Campaign:
    """A grade campaign over ``campaign``'s submitted (not yet reviewed) assignments.

    Items are ``assignment:<id>`` drawn by their kind (:func:`grade_item_of`), grouped by
    their HIT (the winner per group is the best answer to each HIT). The new campaign has
    the same owner and ``source_campaign`` set to ``campaign``. Without ``set_size`` the
    smallest number of extra repeats and then the smallest set size 4..10 that fit the
    number of submissions are used (so every submission is shown at least ``repeats``
    times). Raises :class:`KindValidationError` when there are fewer than 4 submissions or
    the kind cannot be drawn.
    """
    submitted = list(
        Assignment.objects.filter(hit__campaign=campaign, hit__is_gold=False, status=S.SUBMITTED)
        .exclude(answer=None)
        .select_related("hit")
        .order_by("id")
    )
    if len(submitted) < 4:
        raise KindValidationError(
            {
                "items": f"grading needs at least 4 submitted assignments, {campaign.title!r} has {len(submitted)}"
            }
        )
    items = []
    for a in submitted:
        drawn = grade_item_of(campaign.kind, a.answer, a.hit.payload)
        items.append({**drawn, "id": f"{ASSIGNMENT_PREFIX}{a.pk}", "group": f"hit:{a.hit_id}"})
    if set_size is None:
        set_size, repeats = _fit(len(items), repeats)
    return grading_campaign_create(
        owner_user=campaign.owner_user,
        owner_client=campaign.owner_client,
        items=items,
        set_size=set_size,
        repeats=repeats,
        seed=seed,
        within_groups=False,
        source_campaign=campaign.pk,
        title=title or f"Grade the submissions of “{campaign.title}”"[:200],
        **campaign_fields,
    )


def submissions_grading_apply(
    grade_campaign: Campaign,
    *,
    approve_at: float = 6.0,
    reject_below: float = 4.0,
    min_grades: int = 2,
) -> dict[str, list[int]]:
    """Approve or reject the graded submissions by their mean grade.

    A submission with at least ``min_grades`` grades (from workers other than its author,
    trivial answers left out) is approved when its mean is at least ``approve_at``,
    rejected when below ``reject_below`` (the worker sees the grade in the feedback) and
    left for a person in between. Only assignments still submitted change (the services
    are status-checked), so calling this again changes nothing.

    Returns
    -------
    dict
        Assignment ids: ``approved``, ``rejected``, ``undecided`` (between the thresholds
        or too few grades) and ``skipped`` (no longer submitted).
    """
    if reject_below > approve_at:
        raise ValueError("reject_below must not exceed approve_at")
    source_id = clean_config(grade_campaign.config)["source_campaign"]
    if not source_id:
        raise ValueError(f"{grade_campaign.title!r} does not grade another campaign's submissions")
    source = Campaign.objects.get(pk=source_id)
    if (source.owner_user_id, source.owner_client_id) != (
        grade_campaign.owner_user_id,
        grade_campaign.owner_client_id,
    ):
        raise ValueError("the graded campaign belongs to another requester")
    results = grading_results(grade_campaign)
    by_pk = {
        pk: row
        for item, row in results["items"].items()
        if (pk := _assignment_pk(item)) is not None
    }
    assignments = Assignment.objects.filter(pk__in=list(by_pk), hit__campaign=source).order_by("id")
    out: dict[str, list[int]] = {"approved": [], "rejected": [], "undecided": [], "skipped": []}
    for assignment in assignments:
        row = by_pk[assignment.pk]
        if assignment.status != S.SUBMITTED:
            out["skipped"].append(assignment.pk)
            continue
        verdict = (
            grade_verdict(row["mean"], approve_at=approve_at, reject_below=reject_below)
            if row["n"] >= min_grades
            else "undecided"
        )
        grade = f"{row['mean']:.1f}/10 from {row['n']} other workers"
        if verdict == "approve":
            done = assignment_approve(assignment=assignment, feedback=f"Approved: graded {grade}.")
        elif verdict == "reject":
            done = assignment_reject(
                assignment=assignment,
                feedback=f"Rejected: graded {grade} (below {reject_below:g}).",
            )
        else:
            out["undecided"].append(assignment.pk)
            continue
        key = ("approved" if verdict == "approve" else "rejected") if done else "skipped"
        out[key].append(assignment.pk)
    return out
