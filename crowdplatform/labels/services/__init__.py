"""Writes of the label system (HackSoft style: keyword-only, typed, transactional).

``labels``  attribute groups, label requests, ground truth, withdrawal.
``matches`` :func:`match_record`, the aggregation of matches into labels.
``rates``   live re-estimation of the matching constant ``c_m``.
"""

from crowdplatform.labels.services.labels import (
    LabelConflict,
    attribute_group_create,
    attribute_resolve,
    bbox_check,
    ground_truth_create,
    label_confirm,
    label_request_create,
    label_withdraw,
)
from crowdplatform.labels.services.matches import MatchOutcome, match_record
from crowdplatform.labels.services.rates import rate_estimate_update
from crowdplatform.media.services import image_store

__all__ = [
    "LabelConflict",
    "MatchOutcome",
    "attribute_group_create",
    "attribute_resolve",
    "bbox_check",
    "ground_truth_create",
    "image_store",
    "label_confirm",
    "label_request_create",
    "label_withdraw",
    "match_record",
    "rate_estimate_update",
]
