"""One stored skill per person: Dawid–Skene over game matches with honeypots clamped as
known truths, HIT gold folded in, read by the label acceptance path, shown in the admin
and on the worker's own profile only; accepted crowd labels are no honeypots until
confirmed."""

from __future__ import annotations

import random
from decimal import Decimal

import pytest

from crowdplatform.accounts.models import WorkerSkill
from crowdplatform.labels.models import Label, Match
from tests.labels.factories import game_session, label_request, player, record
from tests.tilegame.game_factories import playable_group
from tilegame.models import HoneypotResult, SessionTile
from tilegame.skills import player_skills_refresh

pytestmark = pytest.mark.django_db


def _honeypot(session, label: Label, name: str, index: int) -> None:
    attribute = label.group.attributes.get(name=name)
    HoneypotResult.objects.create(
        player=session.player,
        session=session,
        label=label,
        attribute=attribute,
        correct=attribute.pk == label.attribute_id,
        action_index=index,
    )


def _wrong(name: str) -> str:
    return {"soft": "hard", "medium": "soft", "hard": "medium"}[name]


def test_honeypots_clamped_in_dawid_skene_expose_a_majority_that_agrees_on_wrong_answers(robot):
    group = playable_group(per_attribute=2)
    truths = list(Label.objects.filter(group=group, status=Label.Status.GROUND_TRUTH))
    rng = random.Random(3)
    requests = [
        (label_request(robot[0], group, min_matches=1000), rng.choice(["soft", "medium", "hard"]))
        for _ in range(8)
    ]
    ring = [player(trusted=False) for _ in range(3)]  # agree with each other, always wrong
    honest = player(trusted=False)
    for someone in [*ring, honest]:
        session = game_session(group, someone)
        for label, truth in requests:
            record(label, truth if someone is honest else _wrong(truth), session)
        for i, label in enumerate(truths):
            truth = label.attribute.name
            _honeypot(session, label, truth if someone is honest else _wrong(truth), i)
    assert player_skills_refresh() == 4
    skill = {s.user_id: s for s in WorkerSkill.objects.all()}
    # on the requests the ring is the majority; the clamped honeypots tell who is right
    assert skill[honest.pk].game_accuracy > 0.9 and skill[honest.pk].reliability > 0.85
    for member in ring:
        assert skill[member.pk].game_accuracy < 0.2 and skill[member.pk].reliability < 0.2
        assert skill[member.pk].honeypots_seen == len(truths)
        assert skill[member.pk].honeypots_correct == 0
    matrix = skill[honest.pk].confusion[str(group.pk)]
    assert matrix["classes"] == ["hard", "medium", "soft"] and len(matrix["matrix"]) == 3
    assert skill[honest.pk].game_answers == len(requests) + len(truths)


def test_the_refreshed_skill_weighs_in_the_next_decision(robot):
    group = playable_group(per_attribute=2)
    label = label_request(robot[0], group, min_matches=2, accept_confidence=Decimal("0.9"))
    liar, other = player(), player()
    record(label, "soft", game_session(group, liar))
    WorkerSkill.objects.filter(user=liar).update(reliability=0.1)  # a refresh found them out
    record(label, "soft", game_session(group, other))
    label.refresh_from_db()
    weights = {e["player"]: e["reliability"] for e in label.decision["evidence"]}
    assert weights == {liar.pk: 0.1, other.pk: 0.97}
    assert label.status == "request"  # the liar's agreement now counts against "soft"


def test_a_worker_sees_their_own_skill_on_their_profile_and_nobody_elses(client):
    from tests.factories import UserFactory

    me, other = UserFactory(username="me"), UserFactory(username="other")
    WorkerSkill.objects.create(user=me, reliability=0.83, honeypots_seen=5, honeypots_correct=5)
    WorkerSkill.objects.create(user=other, reliability=0.12)
    client.force_login(me)
    page = client.get("/accounts/profile/").content.decode()
    assert 'data-testid="skill-reliability">0.83<' in page
    assert "0.12" not in page
    assert "Your game matches count towards labels." in page


def test_the_admin_lists_every_workers_skill(admin_client):
    someone = player(reliability=0.42)
    page = admin_client.get("/admin/accounts/workerskill/").content.decode()
    assert someone.username in page and "0.42" in page


@pytest.mark.usefixtures("small_boards")
def test_an_accepted_crowd_label_is_neither_known_tile_nor_honeypot_until_confirmed(robot, worker):
    from crowdplatform.labels.services import label_confirm
    from tilegame.services import game_session_create

    group = playable_group(per_attribute=2)
    crowd = label_request(robot[0], group, min_matches=1)
    assert record(crowd, "soft", game_session(group)).accepted
    used = set()
    for _ in range(12):
        session = game_session_create(player=worker, group=group)
        used |= set(SessionTile.objects.filter(session=session).values_list("label_id", flat=True))
    assert crowd.pk not in used
    label_confirm(label=crowd)
    for _ in range(12):
        session = game_session_create(player=worker, group=group)
        used |= set(SessionTile.objects.filter(session=session).values_list("label_id", flat=True))
    assert crowd.pk in used
    assert Match.objects.filter(label=crowd).count() == 1
