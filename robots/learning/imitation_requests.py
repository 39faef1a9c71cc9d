"""Writes of an imitation request: seed 000's scenario (§V-A), all seven steps.

What a robot would do for its user, done on the platform's side and owned by the robot
client (every campaign and job belongs to it):

1. :func:`imitation_request_create` -- the user's model, class name and part names;
2. in the same transaction, the robot posts a **fully specified build campaign**: the
   user's class with the user's part names and ``distractors`` other classes of the
   paper with theirs (goal inference needs them), ``demos_per_class`` HITs each;
3. :func:`imitation_request_advance` approves the submitted answers (the robot's review)
   and, once every HIT is done (or the campaign's lifetime is over), finishes the
   campaign and posts **rate HITs**: ten approved models of one class per HIT;
4. once they are rated, it requests a **goal model** trained on the campaign's fully
   specified answers (``learning.train_goal_model``) and, if ``practice_builds`` is set,
   dispatches that many ``build_model`` jobs of approved demonstrations: their outcomes
   fit the robot's learned difficulty (:mod:`robots.learning.difficulty`);
5. when the model is ready (and the practice builds are finished) it **infers the goal**
   of the user's model under that version;
6. and finds the **three candidates** (d, sd, vd) among the demonstrations of the
   inferred class; ``d`` uses the learned difficulty when it won;
7. :func:`imitation_request_choose` -- the user picks one; a ``build_model``
   :class:`~robots.jobs.models.RobotJob` goes to the robot (key ``imitation:<id>``). With
   ``builder="platform"`` the platform's simulated MuJoCo arm claims and builds it
   (:func:`platform_arm_build`, task ``learning.imitation_build``); with ``"robot"`` the
   robot client claims it over the job API. The outcome (and a render) is the job's.

Each step is a conditional move of ``status`` made under the request's row lock, so the
beat task (``learning.imitation_advance``) and the page's polling may both call
:func:`imitation_request_advance` at any time: nothing is posted or dispatched twice.
No network I/O happens under the lock; tasks are enqueued after commit.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from datetime import timedelta
from decimal import Decimal
from typing import Any

from django.db import transaction
from django.utils import timezone

from crowdplatform.accounts.models import RobotClient
from crowdplatform.celery import app as celery_app
from crowdplatform.core.errors import Conflict, InvalidInput
from hits.kinds import KindValidationError
from hits.kinds.build import MAX_CLASS_NAME, clean_grid, clean_part_names, clean_text
from hits.kinds.rate import MAX_MODELS
from hits.models import Assignment, Campaign
from hits.selectors import progress_of
from hits.services import HitItem, assignment_approve, campaign_create, campaign_finish
from robots.imitation.vocabulary import CLASSES, PARTS
from robots.jobs.models import RobotJob
from robots.jobs.services import job_claim, job_create, job_finish, job_progress
from robots.learning import difficulty as learned
from robots.learning import selectors, services
from robots.learning.models import GoalModelVersion, ImitationRequest

logger = logging.getLogger(__name__)

S = ImitationRequest.Status

MAX_DEMOS_PER_CLASS = 100
MAX_DISTRACTORS = len(CLASSES) - 1
MAX_RATERS = 10
MAX_PRACTICE_BUILDS = 200
SCORES = ("d", "sd", "vd")

#: What the robot pays and allows (a small, fixed offer; the seed paid per HIT).
REWARD = Decimal("0.05")
ASSIGNMENT_DURATION = timedelta(minutes=30)
LIFETIME = timedelta(days=7)
AUTO_APPROVAL_DELAY = timedelta(days=3)
ROBOT_FEEDBACK = "Approved by the robot."


class ImitationRequestConflict(Conflict):
    """The request is not at the step the action needs (e.g. choosing twice)."""

    default_code = "imitation_request_conflict"


def _now_iso() -> str:
    return timezone.now().isoformat()


def _norm(name: str) -> str:
    return " ".join(name.split()).casefold()


# ------------------------------------------------------------------------- step 1 and 2
def _bounded(value: Any, *, field: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise InvalidInput(f"A whole number from {low} to {high}.", field=field)
    return int(value)


def _clean_demonstration(
    grid: Any, class_name: Any, part_names: Any
) -> tuple[list[int], str, list[str]]:
    """The user's model and labels, checked like a partially specified build answer."""
    try:
        cells = clean_grid(grid, field="grid")
        name = clean_text(
            class_name,
            field="class_name",
            max_length=MAX_CLASS_NAME,
            required=True,
            what="the class name (what you built)",
        )
        names = clean_part_names(part_names)
    except KindValidationError as exc:
        field, detail = next(iter(exc.errors.items()))
        raise InvalidInput(str(detail), field=field) from None
    used = [any(c == code for c in cells) for code in range(1, 5)]
    for i, colour in enumerate(("red", "yellow", "green", "blue")):
        if used[i] and not names[i]:
            raise InvalidInput(
                f"Name the {colour} part (you used {colour} blocks).", field=f"part_names[{i}]"
            )
    return cells, name, [n if u else "" for n, u in zip(names, used, strict=True)]


def distractor_classes(class_name: str, count: int) -> list[str]:
    """The first ``count`` classes of the paper other than ``class_name``."""
    own = _norm(class_name)
    return [c for c in CLASSES if c != own][:count]


def imitation_request_create(
    *,
    owner: Any,
    client: RobotClient,
    grid: Any,
    class_name: Any,
    part_names: Any,
    demos_per_class: int = 10,
    distractors: int = MAX_DISTRACTORS,
    raters_per_hit: int = 3,
    practice_builds: int = 0,
    builder: str = ImitationRequest.Builder.PLATFORM,
) -> ImitationRequest:
    """Step 1 (the user's model) and step 2 (the robot posts its build campaign).

    Raises :class:`InvalidInput` naming the field for a bad model or label, a robot the
    user does not own, or sizes out of bounds; nothing is stored then.
    """
    if client is None or client.owner_id != getattr(owner, "pk", None) or not client.is_active:
        raise InvalidInput("Choose one of your own active robot clients.", field="client")
    cells, name, names = _clean_demonstration(grid, class_name, part_names)
    demos_per_class = _bounded(
        demos_per_class, field="demos_per_class", low=1, high=MAX_DEMOS_PER_CLASS
    )
    distractors = _bounded(distractors, field="distractors", low=1, high=MAX_DISTRACTORS)
    raters_per_hit = _bounded(raters_per_hit, field="raters_per_hit", low=1, high=MAX_RATERS)
    practice_builds = _bounded(
        practice_builds, field="practice_builds", low=0, high=MAX_PRACTICE_BUILDS
    )
    if builder not in ImitationRequest.Builder.values:
        raise InvalidInput("Choose platform or robot.", field="builder")
    with transaction.atomic():
        request = ImitationRequest.objects.create(
            owner=owner,
            client=client,
            status=S.COLLECTING,
            grid=cells,
            class_name=name,
            part_names=names,
            distractors=distractor_classes(name, distractors),
            demos_per_class=demos_per_class,
            raters_per_hit=raters_per_hit,
            practice_builds=practice_builds,
            builder=builder,
            history={"demonstrated": _now_iso(), S.COLLECTING: _now_iso()},
        )
        request.build_campaign = _build_campaign_post(request)
        request.save(update_fields=["build_campaign"])
    _enqueue_advance(request.pk)
    return request


def _build_campaign_post(request: ImitationRequest) -> Campaign:
    """Step 2: the fully specified build campaign, the user's class first."""
    classes = [(request.class_name, list(request.part_names))]
    classes += [(c, list(PARTS[c])) for c in request.distractors]
    items = [
        HitItem(payload={"class_name": name, "part_names": parts})
        for name, parts in classes
        for _ in range(request.demos_per_class)
    ]
    return campaign_create(
        kind="build",
        title=f"Build a {request.class_name} and a few other things for {request.client.name}",
        description=(
            "Build block models on a 9 x 9 grid; a robot learns from them what people "
            "mean by each object and its parts."
        ),
        reward=REWARD,
        assignments_per_hit=1,
        assignment_duration=ASSIGNMENT_DURATION,
        lifetime=LIFETIME,
        auto_approval_delay=AUTO_APPROVAL_DELAY,
        config={"data_source": "crowd", "instruction_variant": "detailed", "specified": "full"},
        items=items,
        owner_client=request.client,
        publish=True,
    )


# ------------------------------------------------------------------------- advancing
def _enqueue_advance(request_id: int) -> None:
    transaction.on_commit(  # a lost enqueue is made up by the beat task of the same name
        lambda: celery_app.signature("learning.imitation_advance").delay(request_id=request_id),
        robust=True,
    )


def _approve_submitted(campaign: Campaign) -> int:
    """The robot's review: every submitted answer of its campaign is approved (the kind
    validated it on submit; workers the platform blocked cannot submit)."""
    ids = list(
        Assignment.objects.filter(
            hit__campaign=campaign, status=Assignment.Status.SUBMITTED
        ).values_list("pk", flat=True)
    )
    return sum(
        assignment_approve(assignment=Assignment(pk=pk), feedback=ROBOT_FEEDBACK) for pk in ids
    )


def _complete(campaign: Campaign) -> bool:
    """Every HIT has its approved answers, or the campaign is over."""
    campaign.refresh_from_db(fields=["status"])
    if campaign.status == Campaign.Status.FINISHED:
        return True
    progress = progress_of(campaign)
    return progress["needed"] > 0 and progress["approved"] >= progress["needed"]


def _move(request: ImitationRequest, status: str, **fields: Any) -> None:
    history = dict(request.history or {})
    history.setdefault(status, _now_iso())
    for name, value in fields.items():
        setattr(request, name, value)
    request.status = status
    request.history = history
    request.save(update_fields=["status", "history", "updated_at", *fields])


def _fail(request: ImitationRequest, error: str) -> None:
    _move(request, S.FAILED, error=error[:2000])


def imitation_request_advance(*, request_id: int) -> ImitationRequest | None:
    """Move one request on as far as it can go now (idempotent; None if it is gone)."""
    build_jobs: list[int] = []
    with transaction.atomic():
        request = (
            ImitationRequest.objects.select_for_update(of=("self",))
            .select_related("client", "build_campaign", "rate_campaign")
            .filter(pk=request_id)
            .first()
        )
        if request is None:
            return None
        if request.status == S.COLLECTING:
            _collecting(request)
        if request.status == S.RATING:
            build_jobs = _rating(request)
        if request.status == S.TRAINING:
            _training(request)
        if request.status == S.BUILDING:
            _building(request)
    if request.builder == ImitationRequest.Builder.PLATFORM:
        for job_id in build_jobs:
            _enqueue_build(job_id)
    return request


def _collecting(request: ImitationRequest) -> None:
    campaign = request.build_campaign
    if campaign is None:
        _fail(request, "The build campaign was deleted.")
        return
    _approve_submitted(campaign)
    if not _complete(campaign):
        return
    campaign_finish(campaign=campaign)
    demos = selectors.approved_demonstrations(campaign_ids=[campaign.pk], specified="full")
    by_class: dict[str, list[Any]] = defaultdict(list)
    for demo in demos:
        by_class[demo.class_name].append(demo)
    if len(by_class) < 2:
        _fail(
            request,
            f"The build campaign ended with approved models of {len(by_class)} class(es); "
            "a goal model needs at least two.",
        )
        return
    items = []
    for class_name in sorted(by_class):
        models = by_class[class_name]
        for start in range(0, len(models), MAX_MODELS):
            chunk = models[start : start + MAX_MODELS]
            items.append(
                HitItem(
                    payload={
                        "class_name": class_name,
                        "models": [{"id": d.key, "grid": list(d.grid)} for d in chunk],
                    }
                )
            )
    rate = campaign_create(
        kind="rate",
        title=f"Rate block models for {request.client.name}",
        description="Rate how good each model is as the object it is meant to be (1 to 5).",
        reward=REWARD,
        assignments_per_hit=request.raters_per_hit,
        assignment_duration=ASSIGNMENT_DURATION,
        lifetime=LIFETIME,
        auto_approval_delay=AUTO_APPROVAL_DELAY,
        items=items,
        owner_client=request.client,
        publish=True,
    )
    _move(request, S.RATING, rate_campaign=rate)


def _rating(request: ImitationRequest) -> list[int]:
    """Step 3 done -> step 4: training requested, practice builds dispatched."""
    campaign = request.rate_campaign
    if campaign is None:
        _fail(request, "The rate campaign was deleted.")
        return []
    _approve_submitted(campaign)
    if not _complete(campaign):
        return []
    campaign_finish(campaign=campaign)
    assert request.build_campaign is not None
    version = services.goal_model_training_request(
        campaign_ids=[request.build_campaign.pk],
        specified=GoalModelVersion.Specified.FULL,
        requested_by=request.owner,
    )
    jobs = _practice_jobs(request)
    _move(request, S.TRAINING, goal_model=version)
    return jobs


def _practice_jobs(request: ImitationRequest) -> list[int]:
    """``practice_builds`` build jobs of the campaign's approved demonstrations (spread
    over them, cycling when there are fewer); returns the ids of new pending jobs."""
    if not request.practice_builds or request.build_campaign is None:
        return []
    demos = selectors.approved_demonstrations(
        campaign_ids=[request.build_campaign.pk], specified="full"
    )
    if not demos:
        return []
    created = []
    for k in range(request.practice_builds):
        demo = demos[(k * 7919) % len(demos)] if len(demos) > 1 else demos[0]
        job, new = job_create(
            client=request.client,
            kind=RobotJob.Kind.BUILD_MODEL,
            key=f"imitation:{request.pk}:practice:{k}",
            source=f"imitation:{request.pk}",
            payload={
                "grid": list(demo.grid),
                "class_name": demo.class_name,
                "purpose": "practice",
                "demonstration": demo.key,
                "imitation_request": request.pk,
            },
        )
        if new:
            created.append(job.pk)
    return created


def practice_jobs_of(request: ImitationRequest):
    return RobotJob.objects.filter(
        client=request.client, key__startswith=f"imitation:{request.pk}:practice:"
    )


def _training(request: ImitationRequest) -> None:
    """Steps 5 and 6 once the goal model is ready and the practice builds are done."""
    if request.goal_model_id is None:
        _fail(request, "The goal model version was deleted.")
        return
    version = GoalModelVersion.objects.defer("parameters", "candidate_pool").get(
        pk=request.goal_model_id
    )
    if version.status == GoalModelVersion.Status.FAILED:
        _fail(request, f"Training failed: {version.error}")
        return
    if version.status != GoalModelVersion.Status.READY:
        return
    if practice_jobs_of(request).exclude(status__in=RobotJob.FINISHED).exists():
        return
    model = None
    if request.practice_builds:
        model = learned.difficulty_model_fit(client=request.client, seed=request.pk)
    model = model or learned.latest_difficulty_model(client=request.client)
    try:
        inference = services.goal_infer(grid=request.grid, version=version)
        candidates = services.candidates_find(
            grid=request.grid,
            version=version,
            learned_difficulty=learned.learned_difficulty_for(model),
        )
    except services.NoDemonstrationsOfClass as exc:
        _fail(request, str(exc))
        return
    _move(
        request,
        S.CHOOSING,
        inference=inference,
        candidates=candidates,
        difficulty_model=model,
    )


def _building(request: ImitationRequest) -> None:
    job = RobotJob.objects.filter(pk=request.job_id).first() if request.job_id else None
    if job is None:
        _fail(request, "The robot job was deleted.")
    elif job.status == RobotJob.Status.CANCELLED:
        _fail(request, "The robot job was cancelled.")
    elif job.status in (RobotJob.Status.DONE, RobotJob.Status.FAILED):
        _move(request, S.DONE)


def imitation_requests_advance_open() -> int:
    """The beat task: every open request moved on; returns how many changed status."""
    changed = 0
    for pk, status in ImitationRequest.objects.filter(status__in=ImitationRequest.OPEN).values_list(
        "pk", "status"
    ):
        try:
            fresh = imitation_request_advance(request_id=pk)
        except Exception:  # one broken request must not stop the others
            logger.exception("imitation request %s could not advance", pk)
            continue
        changed += int(fresh is not None and fresh.status != status)
    return changed


# ------------------------------------------------------------------------- step 7
def imitation_request_choose(*, request: ImitationRequest, score: str) -> ImitationRequest:
    """The user's pick (``d``, ``sd`` or ``vd``) becomes the robot's build job.

    Choosing the same candidate again returns the request unchanged; another one after
    a choice, or a choice before the candidates exist, is a :class:`ImitationRequestConflict`.
    """
    if score not in SCORES:
        raise InvalidInput("Choose d, sd or vd.", field="score")
    with transaction.atomic():
        locked = (
            ImitationRequest.objects.select_for_update(of=("self",))
            .select_related("client")
            .get(pk=request.pk)
        )
        if locked.chosen:
            if locked.chosen == score:
                return locked
            raise ImitationRequestConflict(
                f"You chose the {locked.chosen} candidate already.", code="already_chosen"
            )
        if locked.status != S.CHOOSING:
            raise ImitationRequestConflict(
                "There are no candidates to choose from yet.", code="not_choosing"
            )
        candidate = next(
            c for c in (locked.candidates or {}).get("candidates", []) if c["score"] == score
        )
        job, _ = job_create(
            client=locked.client,
            kind=RobotJob.Kind.BUILD_MODEL,
            key=f"imitation:{locked.pk}",
            source=f"imitation:{locked.pk}",
            payload={
                "grid": list(candidate["grid"]),
                "class_name": candidate["class_name"],
                "part_names": candidate["part_names"],
                "score": score,
                "demonstration": candidate["key"],
                "purpose": "imitate",
                "imitation_request": locked.pk,
            },
        )
        locked.chosen = score
        _move(locked, S.BUILDING, chosen=score, job=job)
        if locked.builder == ImitationRequest.Builder.PLATFORM:
            _enqueue_build(job.pk)
    return locked


def _enqueue_build(job_id: int) -> None:
    transaction.on_commit(  # never a 500 after the commit: the job stays claimable
        lambda: celery_app.signature("learning.imitation_build").delay(job_id=job_id),
        robust=True,
    )


# ------------------------------------------------------------------------- the platform's arm
def platform_arm_build(*, job_id: int) -> RobotJob | None:
    """The platform's simulated robot does one build job: claim it, build the model in
    MuJoCo (:class:`robots.sim.arm.BlockArm`), render the result, store the render as an
    image of the robot, report the outcome. Idempotent: a job no longer pending is left
    alone. The imitation request is moved on afterwards."""
    job = RobotJob.objects.select_related("client").filter(pk=job_id).first()
    if job is None or job.status != RobotJob.Status.PENDING:
        return job
    claim_id = f"platform-arm:{job.pk}:{job.attempts + 1}"
    claimed = job_claim(client=job.client, claim_id=claim_id, kinds=[job.kind], job_ids=[job.pk])
    if not claimed:
        return job
    from crowdplatform.media.services import image_store
    from robots.sim.arm import BlockArm

    job_progress(
        client=job.client, job_id=job.pk, claim_id=claim_id, progress={"stage": "building"}
    )
    grid = (job.payload or {}).get("grid")
    try:
        with BlockArm(seed=job.pk) as arm:
            report = arm.build(grid, seed=job.pk)
            outcome = report.to_outcome()
            if (job.payload or {}).get("purpose") != "practice":
                image, _ = image_store(upload=arm.render_png(), client=job.client)
                outcome["render_image_id"] = image.pk
    except (TypeError, ValueError) as exc:
        finished, _ = job_finish(
            client=job.client,
            job_id=job.pk,
            claim_id=claim_id,
            status=RobotJob.Status.FAILED,
            outcome={"error": "bad_payload", "detail": str(exc)[:500]},
        )
        return finished
    finished, _ = job_finish(
        client=job.client,
        job_id=job.pk,
        claim_id=claim_id,
        status=RobotJob.Status.DONE,
        outcome=outcome,
    )
    request_id = (job.payload or {}).get("imitation_request")
    if isinstance(request_id, int):
        imitation_request_advance(request_id=request_id)
    return finished
