"""Robot REST API for campaigns: create (validated by the kind), progress, publish/pause,
results; owner vs another robot (404) vs no token (401) vs a browser session (403)."""

from __future__ import annotations

import pytest

from hits.models import HIT, Assignment, Campaign
from hits.services import assignment_accept, assignment_approve, assignment_submit
from tests.factories import UserFactory

pytestmark = pytest.mark.django_db


def body(**overrides):
    data = {
        "kind": "yesno",
        "title": "Is it a cup?",
        "description": "Look and answer.",
        "instructions": "Answer yes or no.",
        "reward": "0.05",
        "assignments_per_hit": 2,
        "assignment_duration_seconds": 600,
        "lifetime_seconds": 86400,
        "auto_approval_delay_seconds": 3600,
        "config": {"strict": True},
        "payloads": [{"question": "Cup?"}, {"question": "Mug?"}],
        "publish": True,
    }
    data.update(overrides)
    return data


def create(api, **overrides):
    response = api.post("/api/v1/campaigns/", body(**overrides), format="json")
    assert response.status_code == 201, response.json()
    return response.json()


def test_create_publishes_with_hits_and_progress(robot_api, robot):
    data = create(robot_api)
    campaign = Campaign.objects.get(pk=data["id"])
    assert campaign.owner_client == robot[0] and campaign.owner_user is None
    assert campaign.status == "published" and campaign.expires_at is not None
    assert list(campaign.hits.values_list("payload", flat=True)) == [
        {"question": "Cup?"},
        {"question": "Mug?"},
    ]
    assert data["status"] == "published"
    assert data["config"] == {"strict": True}
    assert data["assignment_duration_seconds"] == 600
    assert data["progress"] == {
        "hits": 2,
        "needed": 4,
        "approved": 0,
        "submitted": 0,
        "accepted": 0,
        "rejected": 0,
        "percent_done": 0,
    }


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        (
            {"payloads": [{"question": "ok"}, {"question": "ok"}, {"question": ""}]},
            "payloads[2].question",
        ),
        ({"payloads": [{"question": "ok"}, "not an object"]}, "payloads[1].payload"),
        ({"payloads": []}, "payloads"),
        ({"config": {"colour": "red"}}, "config.colour"),
        ({"config": []}, "config"),
        ({"kind": "nope"}, "kind"),
        ({"reward": "-1"}, "reward"),
        ({"assignments_per_hit": 0}, "assignments_per_hit"),
        ({"assignment_duration_seconds": 5}, "assignment_duration_seconds"),
        (
            {"gold": [{"payload": {"question": "Cup?"}, "answer": {"value": "perhaps"}}]},
            "gold[0].gold_answer.value",
        ),
        ({"requirements": [{"system": "approval_rate", "comparator": ">="}]}, "requirements"),
    ],
)
def test_bad_input_is_a_400_naming_the_field_and_stores_nothing(robot_api, overrides, field):
    response = robot_api.post("/api/v1/campaigns/", body(**overrides), format="json")
    assert response.status_code == 400
    assert field in response.json(), response.json()
    assert not Campaign.objects.exists() and not HIT.objects.exists()


def test_gold_and_requirements_are_stored(robot_api):
    data = create(
        robot_api,
        gold=[{"payload": {"question": "Is 2 even?"}, "answer": {"value": "yes"}}],
        requirements=[{"system": "approval_rate", "comparator": ">=", "value": "90"}],
    )
    gold = HIT.objects.get(campaign_id=data["id"], is_gold=True)
    assert gold.gold_answer == {"value": "yes", "comment": ""}
    assert data["gold_hits"] == 1 and data["progress"]["hits"] == 2
    assert data["requirements"] == [
        {
            "system": "approval_rate",
            "qualification_type": None,
            "comparator": ">=",
            "value": "90.00",
        }
    ]


def test_list_detail_and_transitions_of_own_campaigns(robot_api):
    data = create(robot_api, publish=False)
    assert data["status"] == "draft"
    listing = robot_api.get("/api/v1/campaigns/").json()
    assert listing["count"] == 1 and listing["results"][0]["id"] == data["id"]
    url = f"/api/v1/campaigns/{data['id']}/"
    assert robot_api.post(url + "publish/").json()["status"] == "published"
    assert robot_api.post(url + "pause/").json()["status"] == "paused"
    assert robot_api.post(url + "publish/").json()["status"] == "published"
    assert robot_api.post(url + "finish/").json()["status"] == "finished"
    refused = robot_api.post(url + "publish/")
    assert refused.status_code == 409 and "finished" in refused.json()["detail"]


def test_results_hold_approved_answers_and_the_aggregate(robot_api):
    data = create(robot_api)
    first, second = HIT.objects.filter(campaign_id=data["id"]).order_by("id")
    workers = [UserFactory(username=f"w{i}") for i in range(3)]
    for w, value in zip(workers[:2], ("yes", "no"), strict=True):
        a = assignment_submit(
            assignment=assignment_accept(hit=first, worker=w), answer={"value": value}
        )
        assignment_approve(assignment=a)
    pending = assignment_accept(hit=second, worker=workers[2])
    assignment_submit(assignment=pending, answer={"value": "yes"})  # not approved: not a result
    results = robot_api.get(f"/api/v1/campaigns/{data['id']}/results/").json()
    assert results["count"] == 2 and results["progress"]["approved"] == 2
    by_hit = {r["hit_id"]: r for r in results["results"]}
    assert [a["answer"]["value"] for a in by_hit[first.pk]["answers"]] == ["yes", "no"]
    assert {a["worker_id"] for a in by_hit[first.pk]["answers"]} == {workers[0].pk, workers[1].pk}
    assert by_hit[first.pk]["aggregate"] == {"yes": 1, "no": 1, "majority": "yes"}
    assert by_hit[second.pk]["answers"] == [] and by_hit[second.pk]["aggregate"] is None
    assert Assignment.objects.get(pk=pending.pk).status == "submitted"


def test_another_robot_gets_404_everywhere(robot_api, other_robot_api):
    data = create(robot_api, publish=False)
    url = f"/api/v1/campaigns/{data['id']}/"
    assert other_robot_api.get("/api/v1/campaigns/").json()["count"] == 0
    for method, suffix in (
        ("get", ""),
        ("post", "publish/"),
        ("post", "pause/"),
        ("get", "results/"),
    ):
        assert getattr(other_robot_api, method)(url + suffix).status_code == 404
    assert Campaign.objects.get(pk=data["id"]).status == "draft"


def test_unauthenticated_is_401_and_a_browser_session_is_403(anon_client, worker_client, robot_api):
    data = create(robot_api)
    for client, expected in ((anon_client, 401), (worker_client, 403)):
        assert client.get("/api/v1/campaigns/").status_code == expected
        assert client.get(f"/api/v1/campaigns/{data['id']}/results/").status_code == expected
        response = client.post("/api/v1/campaigns/", body(), format="json")
        assert response.status_code == expected
    assert Campaign.objects.count() == 1
