"""HIT errors are application errors: the one DRF exception handler answers them, with the
body the API always had (``detail``) and a stable ``code``."""

from __future__ import annotations

import pytest

from crowdplatform.core.errors import Conflict, InvalidInput, http_status_of
from hits.exceptions import HitRefused
from hits.kinds import KindValidationError
from hits.services import BonusError, CampaignStateError

pytestmark = pytest.mark.django_db

BODY = {
    "kind": "yesno",
    "title": "Is it a cup?",
    "reward": "0.05",
    "assignments_per_hit": 1,
    "assignment_duration_seconds": 600,
    "lifetime_seconds": 86400,
    "auto_approval_delay_seconds": 3600,
    "payloads": [{"question": "Cup?"}],
}


def test_a_refused_transition_is_a_409_with_detail_and_code(robot_api):
    campaign = robot_api.post("/api/v1/campaigns/", BODY, format="json").json()
    url = f"/api/v1/campaigns/{campaign['id']}/"
    assert robot_api.post(url + "finish/").status_code == 200
    refused = robot_api.post(url + "publish/")
    assert refused.status_code == 409
    body = refused.json()
    assert body["code"] == "campaign_state"
    assert "finished and cannot be published again" in body["detail"]
    assert robot_api.get(url).json()["status"] == "finished"


@pytest.mark.parametrize(
    ("error", "status"),
    [
        (CampaignStateError("finished"), 409),
        (HitRefused("full", "This HIT has all the workers it needs."), 409),
        (BonusError("the bonus must be more than 0"), 400),
        (KindValidationError({"payloads[2].question": "required"}), 400),
    ],
)
def test_hit_errors_map_to_their_status(error, status):
    assert isinstance(error, Conflict | InvalidInput)
    assert http_status_of(error) == status


def test_a_kind_error_names_every_field():
    error = KindValidationError({"payloads[2].question": "required", "config": ["a", "b"]})
    assert error.body() == {"payloads[2].question": ["required"], "config": ["a", "b"]}
    assert isinstance(error, ValueError)  # callers that catch ValueError still do


def test_a_refusal_keeps_its_code_and_message():
    refusal = HitRefused("not_qualified", "You are not qualified.")
    assert (refusal.code, refusal.message, refusal.detail) == (
        "not_qualified",
        "You are not qualified.",
        "You are not qualified.",
    )
    assert refusal.body() == {"detail": "You are not qualified.", "code": "not_qualified"}
