"""Serializers of the imitation API: every field validated, output fields listed explicitly."""

from __future__ import annotations

from typing import Any

from drf_spectacular.utils import extend_schema_field
from rest_framework import serializers

from crowdplatform.core.api import RejectUnknownFields
from crowdplatform.core.grid import COLOURS
from robots.learning.models import GoalModelVersion

_CELL = {"type": "integer", "minimum": 0, "maximum": 4}
GRID_SCHEMA = {
    "description": (
        "The 9 x 9 model, row-major: either 81 integers or 9 rows of 9 integers; "
        "0 empty, 1 red, 2 yellow, 3 green, 4 blue."
    ),
    "oneOf": [
        {"type": "array", "items": _CELL, "minItems": 81, "maxItems": 81},
        {
            "type": "array",
            "items": {"type": "array", "items": _CELL, "minItems": 9, "maxItems": 9},
            "minItems": 9,
            "maxItems": 9,
        },
    ],
}
MISSING_SCHEMA = {
    "type": "array",
    "description": (
        "Colours whose blocks are to be ignored (their part name is predicted from the "
        "rest): names red, yellow, green, blue or indices 0..3."
    ),
    "items": {
        "oneOf": [
            {"type": "string", "enum": list(COLOURS)},
            {"type": "integer", "minimum": 0, "maximum": 3},
        ]
    },
}


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@extend_schema_field(GRID_SCHEMA)
class GridField(serializers.Field):
    """81 cell codes 0..4, flat or as 9 rows of 9; always returned flat (81 ints)."""

    default_error_messages = {
        "shape": "Give 81 integers, or 9 rows of 9 integers.",
        "cell": "Every cell must be an integer 0..4 (0 empty, 1 red, 2 yellow, 3 green, 4 blue).",
    }

    def to_internal_value(self, data: Any) -> list[int]:
        if not isinstance(data, list):
            self.fail("shape")
        if len(data) == 9 and all(isinstance(row, list) for row in data):
            if any(len(row) != 9 for row in data):
                self.fail("shape")
            cells = [cell for row in data for cell in row]
        elif len(data) == 81:
            cells = data
        else:
            self.fail("shape")
        if not all(_is_int(c) and 0 <= c <= 4 for c in cells):
            self.fail("cell")
        return [int(c) for c in cells]

    def to_representation(self, value: Any) -> list[int]:
        return [int(c) for c in value]


@extend_schema_field(MISSING_SCHEMA)
class MissingColoursField(serializers.Field):
    """Colour names or indices; returned as canonical names in colour order."""

    default_error_messages = {
        "invalid": "Give a list of colours: red, yellow, green, blue or indices 0..3.",
    }

    def to_internal_value(self, data: Any) -> list[str]:
        if not isinstance(data, list):
            self.fail("invalid")
        wanted = set()
        for item in data:
            if _is_int(item) and 0 <= item < len(COLOURS):
                wanted.add(COLOURS[item])
            elif isinstance(item, str) and item.strip().lower() in COLOURS:
                wanted.add(item.strip().lower())
            else:
                self.fail("invalid")
        return [c for c in COLOURS if c in wanted]

    def to_representation(self, value: Any) -> list[str]:
        return list(value)


class InferRequestSerializer(RejectUnknownFields, serializers.Serializer):
    grid = GridField()
    missing = MissingColoursField(required=False, default=list)


class CandidatesRequestSerializer(RejectUnknownFields, serializers.Serializer):
    grid = GridField()
    class_name = serializers.CharField(
        required=False,
        max_length=100,
        help_text="Class to imitate; inferred by the serving goal model when omitted.",
    )


@extend_schema_field(
    {
        "oneOf": [{"type": "string", "enum": list(GoalModelVersion.Specified.values)}],
        "description": "full (default), partial or any",
    }
)
class SpecifiedChoiceField(serializers.ChoiceField):
    pass


class TrainRequestSerializer(RejectUnknownFields, serializers.Serializer):
    campaign_ids = serializers.ListField(
        child=serializers.IntegerField(min_value=1),
        required=False,
        allow_empty=False,
        max_length=1000,
        help_text="Staff only: build campaigns to train on. Omitted: all build campaigns.",
    )
    specified = SpecifiedChoiceField(
        choices=GoalModelVersion.Specified.values,
        required=False,
        default=GoalModelVersion.Specified.FULL,
        help_text=(
            "Which build answers to learn from: full (fully specified HITs, the default; "
            "seed 000 uses only system-specified data), partial, or any."
        ),
    )


# ------------------------------------------------------------------ responses
class TrainedOnSerializer(serializers.Serializer):
    """What the model that answered learned from."""

    source = serializers.CharField(
        help_text="approved: approved build answers; synthetic: generated demonstrations"
    )
    specified = serializers.CharField(
        allow_null=True,
        help_text=(
            "approved versions: full (fully specified answers only, the default), partial "
            "or any; null for synthetic versions"
        ),
    )
    campaign_ids = serializers.ListField(
        child=serializers.IntegerField(),
        allow_null=True,
        help_text="build campaigns it learned from (null: every build campaign)",
    )
    training_size = serializers.IntegerField(help_text="demonstrations it was fitted on")


InferMpeSerializer = type(
    "InferMpeSerializer",
    (serializers.Serializer,),
    {
        "class": serializers.CharField(),
        "parts": serializers.DictField(
            child=serializers.CharField(allow_blank=True),
            help_text='colour -> part name ("" = colour unused)',
        ),
        "probability": serializers.FloatField(help_text="P(class, four parts | grid)"),
        "__doc__": "The most probable explanation (max-product).",
    },
)

InferResponseSerializer = type(
    "InferResponseSerializer",
    (serializers.Serializer,),
    {
        "model_version": serializers.IntegerField(),
        "trained_on": TrainedOnSerializer(),
        "class": serializers.DictField(child=serializers.FloatField()),
        "parts": serializers.DictField(
            child=serializers.DictField(child=serializers.FloatField()),
            help_text='colour -> {part name -> probability}; "" = colour unused',
        ),
        "mpe": InferMpeSerializer(),
        "missing": serializers.ListField(child=serializers.CharField()),
        "__doc__": "Goal inference: exact marginals and the MPE.",
    },
)


class CandidateSerializer(serializers.Serializer):
    score = serializers.CharField(help_text="the score that chose it: d, sd or vd")
    key = serializers.CharField(help_text='demonstration key, e.g. "assignment:12"')
    grid = serializers.ListField(child=serializers.IntegerField(), min_length=81, max_length=81)
    class_name = serializers.CharField()
    part_names = serializers.DictField(child=serializers.CharField(allow_blank=True))
    scores = serializers.DictField(
        child=serializers.FloatField(), help_text="d, sd and vd of this candidate"
    )
    difficulty = serializers.FloatField()
    satisfaction = serializers.FloatField(help_text="normalised 0..1; 0.5 when unrated")
    ratings = serializers.IntegerField(help_text="number of crowd ratings (0 = unrated)")
    visual_distance = serializers.IntegerField(help_text="differing cells, best translation")
    difficulty_source = serializers.CharField(
        help_text="hand_set: seed 000's d chose it; learned: the robot's learned difficulty"
    )


class CandidatesResponseSerializer(serializers.Serializer):
    model_version = serializers.IntegerField()
    trained_on = TrainedOnSerializer()
    class_name = serializers.CharField()
    class_inferred = serializers.BooleanField()
    class_probability = serializers.FloatField(allow_null=True)
    pool_size = serializers.IntegerField()
    candidates = CandidateSerializer(many=True)


def _inline_enum(values: list[str], description: str) -> dict:
    """An enum schema kept inline (not a shared ``...Enum`` component): other apps also
    have fields named ``status``/``source`` with other choices, and a shared name would
    collide in drf-spectacular's enum naming."""
    return {"oneOf": [{"type": "string", "enum": values}], "description": description}


@extend_schema_field(
    _inline_enum(list(GoalModelVersion.Status.values), "training, then ready or failed")
)
class VersionStatusField(serializers.CharField):
    pass


@extend_schema_field(
    _inline_enum(
        list(GoalModelVersion.Source.values),
        "approved: approved build answers; synthetic: robots.imitation.synthetic",
    )
)
class VersionSourceField(serializers.CharField):
    pass


@extend_schema_field(
    _inline_enum(
        list(GoalModelVersion.Specified.values),
        "full: fully specified build answers only (the default); partial; any: both",
    )
)
class VersionSpecifiedField(serializers.CharField):
    pass


class GoalModelVersionSerializer(serializers.ModelSerializer):
    serving = serializers.SerializerMethodField()
    status = VersionStatusField(read_only=True)
    source = VersionSourceField(read_only=True)
    specified = VersionSpecifiedField(read_only=True)

    class Meta:
        model = GoalModelVersion
        fields = [
            "id",
            "version",
            "status",
            "serving",
            "source",
            "specified",
            "campaign_ids",
            "training_size",
            "metrics",
            "error",
            "created_at",
            "trained_at",
        ]
        read_only_fields = fields

    def get_serving(self, obj: GoalModelVersion) -> bool:
        return obj.pk == self.context.get("serving_id")
