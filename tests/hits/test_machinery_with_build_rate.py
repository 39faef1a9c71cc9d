"""The HIT machinery with the platform's own kinds (build, rate): a robot posts a build
campaign, a worker builds, the requester approves, the robot fetches the results; field
errors name the kind's field; the build kind's gold_match is used; uploads and review."""

from __future__ import annotations

import json

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile
from django.test import Client

from hits.models import HIT, Assignment, Campaign, GoldResult
from hits.services import assignment_accept, assignment_submit

pytestmark = pytest.mark.django_db

FULL = {"data_source": "local", "instruction_variant": "concise", "specified": "full"}
HOUSE = {"class_name": "house", "part_names": ["roof", "wall", "", "door"]}


def cells(**blocks: list[int]) -> list[int]:
    codes = {"red": 1, "yellow": 2, "green": 3, "blue": 4}
    out = [0] * 81
    for colour, indices in blocks.items():
        for i in indices:
            out[i] = codes[colour]
    return out


def build_body(**overrides):
    data = {
        "kind": "build",
        "title": "Build a house",
        "reward": "0.30",
        "assignments_per_hit": 2,
        "assignment_duration_seconds": 900,
        "lifetime_seconds": 86400,
        "auto_approval_delay_seconds": 86400,
        "config": FULL,
        "payloads": [HOUSE, {"class_name": "tree", "part_names": ["", "", "crown", "trunk"]}],
        "publish": True,
    }
    data.update(overrides)
    return data


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        (
            {"payloads": [HOUSE, HOUSE, HOUSE, {"class_name": "car", "part_names": ["a"]}]},
            "payloads[3].part_names",
        ),
        ({"payloads": [{"part_names": ["roof", "", "", ""]}]}, "payloads[0].class_name"),
        ({"config": {**FULL, "specified": "some"}}, "config.specified"),
        (
            {"gold": [{"payload": HOUSE, "answer": {"cells": [0] * 80}}]},
            "gold[0].gold_answer.cells",
        ),
    ],
)
def test_build_campaign_errors_name_the_kind_field(robot_api, overrides, field):
    response = robot_api.post("/api/v1/campaigns/", build_body(**overrides), format="json")
    assert response.status_code == 400
    assert field in response.json(), response.json()
    assert not Campaign.objects.exists()


def test_rate_campaign_config_error(robot_api):
    models = [{"id": f"m{i}", "grid": cells(red=[i])} for i in range(10)]
    body = build_body(
        kind="rate", config={"scale": 7}, payloads=[{"class_name": "house", "models": models}]
    )
    response = robot_api.post("/api/v1/campaigns/", body, format="json")
    assert response.status_code == 400 and "config.scale" in response.json()


def test_robot_posts_worker_builds_requester_approves_robot_reads(
    robot_api, robot, worker, requester
):
    # the robot's owner reviews in the admin
    owner = robot[0].owner
    owner.is_staff = True
    owner.save()
    owner.groups.set(requester.groups.all())
    data = robot_api.post("/api/v1/campaigns/", build_body(), format="json").json()
    house = HIT.objects.get(campaign_id=data["id"], payload__class_name="house")

    web = Client()
    web.force_login(worker)
    page = web.get("/hits/").content.decode()
    assert "Build a house" in page and "$0.30" in page and "15 min" in page
    web.post(f"/hits/{house.pk}/accept/")
    assignment = Assignment.objects.get(worker=worker)
    task = web.get(f"/hits/assignments/{assignment.pk}/").content.decode()
    assert "Build a HOUSE" in task and 'id="build-grid"' in task
    bad = web.post(
        f"/hits/assignments/{assignment.pk}/submit/",
        {"answer": json.dumps({"cells": cells(green=[40]), "title": "", "part_names": []})},
    )
    assert bad.status_code == 400 and "green is not a part of this model" in bad.content.decode()
    model = cells(red=[3, 4, 5], yellow=[12, 13, 14, 21, 23], blue=[22])
    web.post(
        f"/hits/assignments/{assignment.pk}/submit/",
        {"answer": json.dumps({"cells": model, "title": "My house"})},
    )
    assignment.refresh_from_db()
    assert assignment.status == "submitted"

    desk = Client()
    desk.force_login(owner)
    review = desk.get(f"/admin/hits/assignment/{assignment.pk}/change/").content.decode()
    assert "hit-grid" in review
    desk.post(
        "/admin/hits/assignment/",
        {"action": "approve_selected", "_selected_action": [assignment.pk], "index": 0},
    )
    results = robot_api.get(f"/api/v1/campaigns/{data['id']}/results/").json()
    row = next(r for r in results["results"] if r["hit_id"] == house.pk)
    assert row["answers"][0]["answer"]["cells"] == model
    assert row["answers"][0]["answer"]["part_names"] == ["roof", "wall", "", "door"]
    assert row["aggregate"]["count"] == 1
    assert results["progress"]["approved"] == 1 and results["progress"]["needed"] == 4


def test_build_gold_is_matched_up_to_translation(worker, requester):
    from tests.hits.factories import CampaignFactory

    campaign = CampaignFactory(kind="build", config=FULL, owner_user=requester)
    gold_cells = cells(red=[0, 1], yellow=[9])
    gold = HIT.objects.create(
        campaign=campaign,
        payload=HOUSE,
        is_gold=True,
        gold_answer={"cells": gold_cells, "title": "", "part_names": ["roof", "wall", "", ""]},
    )
    shifted = cells(red=[40, 41], yellow=[49])
    assignment_submit(
        assignment=assignment_accept(hit=gold, worker=worker), answer={"cells": shifted}
    )
    assert GoldResult.objects.get().correct is True


def test_admin_upload_of_build_payloads_csv(requester):
    from tests.hits.factories import CampaignFactory

    campaign = CampaignFactory(kind="build", config=FULL, owner_user=requester, status="draft")
    desk = Client()
    desk.force_login(requester)
    content = (
        'class_name,part_names\nhouse,"[""roof"", ""wall"", """", ""door""]"\n'
        'boat,"[""hull"", """", """", ""sail""]"\n'
    )
    response = desk.post(
        f"/admin/hits/campaign/{campaign.pk}/upload/",
        {"file": SimpleUploadedFile("builds.csv", content.encode())},
    )
    assert response.status_code == 302
    assert sorted(HIT.objects.values_list("payload__class_name", flat=True)) == ["boat", "house"]
    bad = desk.post(
        f"/admin/hits/campaign/{campaign.pk}/upload/",
        {"file": SimpleUploadedFile("b.csv", b"class_name\ncar\n")},
    )
    assert "row[1].part_names" in bad.content.decode()
    assert HIT.objects.count() == 2
