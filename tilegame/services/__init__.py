"""Writes of the tilegame app (HackSoft style: keyword-only, typed, transactional).

``labels``  attribute groups, images, label requests, ground truth, withdrawal.
``matches`` :func:`match_record`, the aggregation of matches into labels.
``rates``   live re-estimation of the matching constant ``c_m``.

The game's own services (sessions, Proof of Play) live in their own modules here.
"""

from .labels import (
    LabelConflict,
    attribute_group_create,
    attribute_resolve,
    bbox_check,
    ground_truth_create,
    image_store,
    label_request_create,
    label_withdraw,
)
from .matches import MatchOutcome, match_record
from .rates import rate_estimate_update

__all__ = [
    "LabelConflict",
    "MatchOutcome",
    "attribute_group_create",
    "attribute_resolve",
    "bbox_check",
    "ground_truth_create",
    "image_store",
    "label_request_create",
    "label_withdraw",
    "match_record",
    "rate_estimate_update",
]
