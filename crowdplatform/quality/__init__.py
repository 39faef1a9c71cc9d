"""PURE: answer aggregation and quality statistics (no Django imports).

Majority vote, Dawid–Skene worker-skill estimation, the Wilson score interval and
spam signals live here, so that HITs and the game share one implementation.

Modules
-------
wilson
    :func:`wilson_interval` (seed 001 eq. 6-7), :func:`z_for_confidence`.
majority
    :func:`majority`, :func:`majority_vote`, :func:`acceptance`, :func:`matches_needed`.
dawid_skene
    :class:`DawidSkene` (EM estimator of true labels and worker confusion matrices),
    :func:`encode_answers`.
spam
    Gold-standard scoring and spammer verdicts (raw rate and Wilson upper bound),
    tolerant rate gold, the new-account gate, duplicate answers, blank work.
posterior
    Skill-weighted label posteriors and acceptance decisions (``decide``; the paper's
    ``share`` rule as an option), one match per player.
rings
    Accounts that agree with each other and with nobody else.
overlap
    Dynamic overlap (more answers until confident) and need-weighted request scheduling
    with exact inclusion probabilities for the ETA.
geometry, coco
    Polygons, masks, outline consensus (IoU + Hungarian, pixel majority); COCO RLE.
partition
    Grouping consensus: signed graph, correlation clustering, adjusted Rand index.
grading
    Grade-set design, mean/interval, Bradley–Terry, winners and unusable groups.

The heavier modules (scipy, OpenCV) are imported by name, not re-exported here.
"""

from crowdplatform.quality.dawid_skene import DawidSkene, encode_answers
from crowdplatform.quality.majority import (
    MajorityResult,
    acceptance,
    as_fraction,
    majority,
    majority_vote,
    matches_needed,
)
from crowdplatform.quality.spam import (
    GoldScore,
    answer_digest,
    canonical_answer,
    duplicate_submissions,
    gold_error_rate,
    is_blank,
    is_spammer,
    score_gold,
)
from crowdplatform.quality.wilson import Z_95, wilson_interval, z_for_confidence

__all__ = [
    "Z_95",
    "DawidSkene",
    "GoldScore",
    "MajorityResult",
    "acceptance",
    "answer_digest",
    "as_fraction",
    "canonical_answer",
    "duplicate_submissions",
    "encode_answers",
    "gold_error_rate",
    "is_blank",
    "is_spammer",
    "majority",
    "majority_vote",
    "matches_needed",
    "score_gold",
    "wilson_interval",
    "z_for_confidence",
]
