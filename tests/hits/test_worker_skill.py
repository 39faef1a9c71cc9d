"""HIT gold feeds the one worker reputation the game's label acceptance reads too."""

from __future__ import annotations

import pytest

from crowdplatform.accounts.models import WorkerSkill
from crowdplatform.accounts.services import skill_reliability
from hits.skills import worker_gold_refresh
from tests.factories import UserFactory
from tests.hits.factories import CampaignFactory, HITFactory
from tests.hits.test_trust_gold import GOLD_YES, yes_no

pytestmark = pytest.mark.django_db


def test_hit_gold_feeds_the_same_reliability():
    worker = UserFactory(username="golden")
    campaign = CampaignFactory(spam_min_gold=100)
    for value in ["yes", "yes", "yes", "no"]:
        yes_no(HITFactory(campaign=campaign, is_gold=True, gold_answer=GOLD_YES), worker, value)
    WorkerSkill.objects.create(user=worker, honeypots_seen=4, honeypots_correct=4)
    assert worker_gold_refresh() == 1
    skill = WorkerSkill.objects.get(user=worker)
    assert (skill.gold_seen, skill.gold_correct) == (4, 3)
    # (4 honeypots + 3 gold right + 1) / (4 + 4 + 2)
    assert skill.reliability == pytest.approx(0.8)
    assert skill.reliability == skill_reliability(
        honeypots_seen=4, honeypots_correct=4, gold_seen=4, gold_correct=3
    )
