"""Demo content of the robots app: a goal model, so the imitation endpoints work at once.

Runs after the hits demo (INSTALLED_APPS order). Only when no goal model is ready yet:
it trains from the approved build answers if they cover at least two classes, and from
*synthetic* demonstrations (robots.imitation.synthetic; the version's source says
"synthetic") otherwise. A second run changes nothing.
"""

from __future__ import annotations

from robots.learning import selectors, services
from robots.learning.models import GoalModelVersion
from robots.learning.training import (
    TrainingDataError,
    check_training_set,
    training_set_from_demonstrations,
)


def load(ctx) -> None:
    if selectors.serving_version() is not None:
        return
    source = GoalModelVersion.Source.APPROVED
    try:
        check_training_set(training_set_from_demonstrations(selectors.approved_demonstrations()))
    except TrainingDataError:
        source = GoalModelVersion.Source.SYNTHETIC
    version = services.goal_model_train(source=source, requested_by=ctx.requester)
    ctx.say(
        f"Goal model v{version.version} trained on {version.training_size} {version.source} "
        "demonstrations; try POST /api/v1/imitation/infer/ and /api/v1/imitation/candidates/."
    )
