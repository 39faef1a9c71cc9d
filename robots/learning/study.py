"""Seed 000's Experiment 3 on the platform: the survey pages as ``compare`` HITs.

``manage.py reproduce seed000-fig8 --platform`` passes :func:`collect_on_platform` to
:func:`robots.reproduce.seed000.fig8`: every survey page becomes a HIT of one ``compare``
campaign (the participant's own model as "Your model", the d / sd / vd candidates), each
simulated participant is a worker account that accepts its own pages and submits its
ratings through the same services the HIT page uses, the requester approves them, and the
ratings are read back from the kind's aggregate -- so the figure is computed from what the
platform stored. The campaign stays in the admin for a look.
"""

from __future__ import annotations

from datetime import timedelta
from decimal import Decimal

from django.contrib.auth import get_user_model
from django.db import transaction

from crowdplatform.accounts.services import profile_get_or_create, requester_create
from hits.kinds import get_kind
from hits.models import Assignment
from hits.services import (
    HitItem,
    assignment_accept,
    assignment_approve,
    assignment_submit,
    campaign_create,
)
from robots.reproduce.seed000 import StudyQuestion

REQUESTER = "reproduce-study"


def _requester():
    User = get_user_model()
    existing = User.objects.filter(username=REQUESTER).first()
    if existing is not None:
        return existing
    return requester_create(username=REQUESTER, password=None)


def _participant(n: int):
    """A worker account per simulated participant (no password: nobody signs in as it)."""
    User = get_user_model()
    user, created = User.objects.get_or_create(username=f"study-participant-{n + 1}")
    if created:
        user.set_unusable_password()
        user.save(update_fields=["password"])
    profile_get_or_create(user=user)
    return user


def collect_on_platform(questions: list[StudyQuestion]) -> list[dict[str, int]]:
    """Post the pages as compare HITs, answer them as the participants, read them back."""
    kind = get_kind("compare")
    with transaction.atomic():
        campaign = campaign_create(
            kind="compare",
            title=f"seed 000 Experiment 3 (simulated participants), {len(questions)} pages",
            description="Rate the three imitation methods' candidates for one of your models.",
            reward=Decimal("0.00"),
            assignments_per_hit=1,
            assignment_duration=timedelta(minutes=30),
            lifetime=timedelta(days=7),
            auto_approval_delay=timedelta(days=3),
            items=[
                HitItem(
                    payload={
                        "class_name": q.class_name,
                        "question": q.survey,
                        "reference": q.reference,
                        "models": [{"id": m, "grid": g} for m, g in q.candidates.items()],
                    }
                )
                for q in questions
            ],
            owner_user=_requester(),
            publish=True,
        )
    hits = list(campaign.hits.order_by("id"))
    answers: list[dict[str, int]] = []
    for hit, question in zip(hits, questions, strict=True):
        worker = _participant(question.participant)
        assignment = assignment_accept(hit=hit, worker=worker)
        assignment_submit(assignment=assignment, answer={"ratings": dict(question.simulated)})
        assignment_approve(assignment=assignment)
        approved = Assignment.objects.filter(hit=hit, status=Assignment.Status.APPROVED)
        result = kind.aggregate(hit.payload, [a.answer for a in approved], campaign.config)
        answers.append({m: round(v["mean"]) for m, v in result["models"].items()})
    return answers
