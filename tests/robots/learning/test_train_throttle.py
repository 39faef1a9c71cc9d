"""Training is throttled per caller: a robot client cannot keep the workers retraining."""

from __future__ import annotations

import pytest

from robots.learning.models import GoalModelVersion

pytestmark = pytest.mark.django_db
TRAIN = "/api/v1/imitation/train/"


def test_a_caller_over_the_training_rate_gets_429_and_trains_nothing(
    settings, robot_api, other_robot_api, django_capture_on_commit_callbacks
):
    settings.IMITATION_TRAIN_THROTTLE = "2/hour"
    codes = []
    for _ in range(3):
        with django_capture_on_commit_callbacks(execute=True):  # each training runs (and
            codes.append(robot_api.post(TRAIN, {}, format="json").status_code)  # fails: no data)
    assert codes == [202, 202, 429]
    assert GoalModelVersion.objects.count() == 2
    refused = robot_api.post(TRAIN, {}, format="json")
    assert int(refused["Retry-After"]) > 0
    # another client has its own allowance
    assert other_robot_api.post(TRAIN, {}, format="json").status_code == 202
