"""Serializers of the robot REST API: every input field validated, output fields explicit.

Input conventions
    * ``attribute_group``: the group's id (digits) or its name; by name the client's own
      group wins over a platform group (a client cannot create a group with a platform
      group's name, so this only matters if the platform adds one later).
    * ``bbox``: ``[x, y, w, h]`` in pixels, integers, the box inside the image. In a
      multipart form send it as ``bbox=[10,20,30,40]`` or ``bbox=10,20,30,40`` (or the
      field four times).
    * ``hints``: attribute names of the group (a JSON list; in a form the field repeated,
      or one comma-separated value).
"""

from __future__ import annotations

import json
import re
from decimal import Decimal

from django.core.exceptions import ValidationError as DjangoValidationError
from drf_spectacular.utils import extend_schema_field
from rest_framework import serializers

from crowdplatform.core.api import RejectUnknownFields
from crowdplatform.core.jobspec import JobSpecField
from crowdplatform.labels import selectors
from crowdplatform.labels.events import CallbackUrlRejected, callback_url_check
from crowdplatform.labels.models import Attribute, AttributeGroup, Label
from crowdplatform.labels.services.labels import MAX_MIN_MATCHES, bbox_check
from crowdplatform.media.images import ImageRejected, image_verify
from crowdplatform.media.models import Image
from crowdplatform.media.signing import signed_url

# ASCII digits only: "²".isdigit() is true and "--5" passes lstrip("-"), int() takes neither.
INTEGER_TEXT = re.compile(r"-?[0-9]+")


def _client(serializer: serializers.Serializer):
    return serializer.context["client"]


@extend_schema_field(
    {
        "type": "array",
        "items": {"type": "integer", "minimum": 0},
        "minItems": 4,
        "maxItems": 4,
        "description": "[x, y, w, h] in pixels of the upright image: x, y >= 0; w, h >= 1; "
        "the box inside the image.",
    }
)
class BBoxField(serializers.Field):
    """``[x, y, w, h]``: four integers, ``x, y >= 0``, ``w, h > 0``."""

    default_error_messages = {
        "invalid": "Give the box as [x, y, w, h]: four integers.",
        "negative": "x and y must be >= 0.",
        "empty": "w and h must be > 0.",
    }

    def get_value(self, dictionary):
        if hasattr(dictionary, "getlist"):  # multipart / form data
            values = dictionary.getlist(self.field_name)
            if not values:
                return serializers.empty
            return values if len(values) > 1 else values[0]
        return super().get_value(dictionary)

    def to_internal_value(self, data):
        if isinstance(data, str):
            text = data.strip()
            try:
                data = json.loads(text) if text.startswith("[") else text.split(",")
            except ValueError:
                self.fail("invalid")
        if not isinstance(data, list | tuple) or len(data) != 4:
            self.fail("invalid")
        values = []
        for item in data:
            if isinstance(item, bool):
                self.fail("invalid")
            if isinstance(item, int):
                values.append(item)
            elif isinstance(item, float) and item.is_integer():
                values.append(int(item))
            elif isinstance(item, str) and INTEGER_TEXT.fullmatch(item.strip()):
                values.append(int(item.strip()))
            else:
                self.fail("invalid")
        if values[0] < 0 or values[1] < 0:
            self.fail("negative")
        if values[2] <= 0 or values[3] <= 0:
            self.fail("empty")
        return values

    def to_representation(self, value):
        return list(value)


def unknown_group_message(client, ref) -> str:
    """Which groups the client could have meant (platform groups and its own)."""
    names = list(
        selectors.attribute_groups_visible(client=client).values_list("name", flat=True)[:21]
    )
    shown = ", ".join(names[:20]) + (", ..." if len(names) > 20 else "")
    return (
        f"Unknown attribute group {str(ref)[:64]!r}: give the id or name of one of "
        f"{shown or 'none yet'} (GET /api/v1/attribute-groups/)."
    )


@extend_schema_field(
    {"oneOf": [{"type": "integer"}, {"type": "string"}], "description": "id or name"}
)
class AttributeGroupRefField(serializers.Field):
    """An attribute group the client may see, by id or name."""

    default_error_messages = {"unknown": "Unknown attribute group."}

    def to_internal_value(self, data):
        client = _client(self.parent)
        if isinstance(data, bool) or not isinstance(data, int | str) or not str(data).strip():
            raise serializers.ValidationError(unknown_group_message(client, data))
        group = selectors.attribute_group_resolve(client=client, ref=data)
        if group is None:
            raise serializers.ValidationError(unknown_group_message(client, data))
        return group

    def to_representation(self, value):
        return value.name


class HintsField(serializers.ListField):
    """Attribute names; a single form value may hold several, comma-separated."""

    child = serializers.CharField(max_length=64)

    def to_internal_value(self, data):
        if isinstance(data, str):
            data = [data]
        names = super().to_internal_value(data)
        out: list[str] = []
        for name in names:
            out += [part.strip() for part in name.split(",") if part.strip()]
        return out


def _verified_file(value):
    try:
        return image_verify(value)
    except ImageRejected as exc:
        raise serializers.ValidationError(str(exc)) from exc


class ImageUploadSerializer(RejectUnknownFields, serializers.Serializer):
    file = serializers.FileField(allow_empty_file=False, use_url=False)

    def validate_file(self, value):
        return _verified_file(value)


class ImageSerializer(serializers.ModelSerializer):
    url = serializers.SerializerMethodField()

    class Meta:
        model = Image
        fields = ["id", "sha256", "width", "height", "format", "size_bytes", "url", "created_at"]
        read_only_fields = fields

    def get_url(self, obj: Image) -> str:
        request = self.context.get("request")
        url = signed_url(obj.file.name)  # expires: fetch the image again for a fresh one
        return request.build_absolute_uri(url) if request is not None else url


class AttributeSerializer(serializers.ModelSerializer):
    class Meta:
        model = Attribute
        fields = ["id", "name", "supercategory"]
        read_only_fields = ["id"]
        extra_kwargs = {"supercategory": {"required": False}}


class AttributeGroupSerializer(serializers.ModelSerializer):
    attributes = AttributeSerializer(many=True, read_only=True)
    platform = serializers.SerializerMethodField()
    accept_confidence = serializers.DecimalField(
        max_digits=5, decimal_places=4, coerce_to_string=False, read_only=True
    )

    class Meta:
        model = AttributeGroup
        fields = [
            "id",
            "name",
            "description",
            "platform",
            "attributes",
            "min_matches",
            "accept_confidence",
            "aggregation",
            "created_at",
        ]
        read_only_fields = fields

    def get_platform(self, obj: AttributeGroup) -> bool:
        return obj.owner_id is None


class AttributeGroupCreateSerializer(RejectUnknownFields, serializers.Serializer):
    name = serializers.CharField(max_length=64)
    description = serializers.CharField(required=False, allow_blank=True, max_length=2000)
    attributes = AttributeSerializer(many=True)
    min_matches = serializers.IntegerField(required=False, min_value=1, max_value=MAX_MIN_MATCHES)
    accept_confidence = serializers.DecimalField(
        max_digits=5,
        decimal_places=4,
        required=False,
        min_value=Decimal("0.0001"),
        max_value=Decimal("1"),
    )
    aggregation = serializers.ChoiceField(
        choices=AttributeGroup.Aggregation.choices,
        required=False,
        help_text="weighted (default): skill-weighted posterior over distinct players; "
        "share: seed 001's share of matches.",
    )


class _ImageChoiceMixin(serializers.Serializer):
    """Exactly one of ``image`` (a file) and ``image_id`` (an image the client uploaded)."""

    image = serializers.FileField(required=False, allow_empty_file=False, use_url=False)
    image_id = serializers.IntegerField(required=False, min_value=1)

    def validate_image(self, value):
        return _verified_file(value)

    def validate_image_id(self, value):
        image = selectors.image_of_client(client=_client(self), image_id=value)
        if image is None:
            raise serializers.ValidationError(
                f"Unknown image {value}: use the id POST /api/v1/images/ gave this client "
                "(or send the file as image)."
            )
        return image

    def _image_and_box(self, attrs):
        upload, image = attrs.get("image"), attrs.get("image_id")
        if (upload is None) == (image is None):
            message = "Give exactly one of image (a file) and image_id."
            raise serializers.ValidationError({"image": [message], "image_id": [message]})
        source = upload if upload is not None else image
        try:
            bbox_check(attrs["bbox"], source.width, source.height)
        except DjangoValidationError as exc:
            raise serializers.ValidationError(exc.message_dict) from exc


class LabelRequestCreateSerializer(RejectUnknownFields, _ImageChoiceMixin):
    attribute_group = AttributeGroupRefField()
    bbox = BBoxField()
    hints = HintsField(required=False)
    min_matches = serializers.IntegerField(required=False, min_value=1, max_value=MAX_MIN_MATCHES)
    accept_confidence = serializers.DecimalField(
        max_digits=5,
        decimal_places=4,
        required=False,
        min_value=Decimal("0.0001"),
        max_value=Decimal("1"),
    )
    callback_url = serializers.URLField(required=False, allow_blank=True, max_length=500)
    on_accept_job = JobSpecField()

    def validate_callback_url(self, value: str) -> str:
        if value:
            try:
                callback_url_check(value)
            except CallbackUrlRejected as exc:
                raise serializers.ValidationError(str(exc)) from exc
        return value

    def validate(self, attrs):
        group: AttributeGroup = attrs["attribute_group"]
        names = attrs.get("hints") or []
        known = {a.name: a for a in group.attributes.all()}
        unknown = [n for n in names if n not in known]
        if unknown:
            raise serializers.ValidationError(
                {"hints": [f"Not attributes of {group.name!r}: {', '.join(unknown)}."]}
            )
        attrs["hints"] = [known[n] for n in dict.fromkeys(names)]
        self._image_and_box(attrs)
        return attrs


class GroundTruthCreateSerializer(RejectUnknownFields, _ImageChoiceMixin):
    bbox = BBoxField()
    attribute = serializers.CharField(max_length=64)

    def validate(self, attrs):
        group: AttributeGroup = self.context["group"]
        attribute = group.attributes.filter(name=attrs["attribute"]).first()
        if attribute is None:
            raise serializers.ValidationError(
                {"attribute": [f"{attrs['attribute']!r} is not an attribute of {group.name!r}."]}
            )
        attrs["attribute"] = attribute
        self._image_and_box(attrs)
        return attrs


class GroundTruthSerializer(serializers.ModelSerializer):
    attribute = serializers.SlugRelatedField(slug_field="name", read_only=True)
    bbox = BBoxField(read_only=True)

    class Meta:
        model = Label
        fields = ["id", "status", "attribute", "image_id", "bbox", "created_at"]
        read_only_fields = fields


class LabelRequestSerializer(serializers.ModelSerializer):
    """A label request as its client sees it, with its statistics."""

    attribute_group = serializers.CharField(source="group.name", read_only=True)
    attribute_group_id = serializers.IntegerField(source="group_id", read_only=True)
    attribute = serializers.SerializerMethodField()
    bbox = BBoxField(read_only=True)
    hints = serializers.SerializerMethodField()
    counts = serializers.SerializerMethodField()
    wilson_95 = serializers.SerializerMethodField()
    eta_seconds = serializers.SerializerMethodField()
    decision = serializers.SerializerMethodField()
    callback_url = serializers.CharField(read_only=True, help_text='"" when none was given.')
    on_accept_job = serializers.JSONField(
        read_only=True,
        allow_null=True,
        help_text='The robot job made for you on acceptance ({"kind", "payload"}), or null.',
    )
    accept_confidence = serializers.DecimalField(
        max_digits=5, decimal_places=4, coerce_to_string=False, read_only=True
    )

    class Meta:
        model = Label
        fields = [
            "id",
            "status",
            "attribute_group",
            "attribute_group_id",
            "image_id",
            "bbox",
            "hints",
            "attribute",
            "confidence",
            "matches",
            "counts",
            "wilson_95",
            "eta_seconds",
            "decision",
            "min_matches",
            "accept_confidence",
            "callback_url",
            "on_accept_job",
            "created_at",
            "accepted_at",
            "withdrawn_at",
        ]
        read_only_fields = fields

    def _counts(self, obj: Label) -> dict[str, int]:
        cache = self.context.setdefault("_counts", {})
        if obj.pk not in cache:
            cache[obj.pk] = selectors.label_counts(obj)
        return cache[obj.pk]

    def get_attribute(self, obj: Label) -> str | None:
        return obj.attribute.name if obj.attribute_id else None

    def get_hints(self, obj: Label) -> list[str]:
        return sorted(a.name for a in obj.hints.all())

    def get_counts(self, obj: Label) -> dict[str, int]:
        return self._counts(obj)

    @extend_schema_field(
        {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
    )
    def get_wilson_95(self, obj: Label) -> list[float]:
        return selectors.label_wilson_95(obj, self._counts(obj))

    @extend_schema_field({"type": "number", "format": "double", "nullable": True})
    def get_eta_seconds(self, obj: Label) -> float | None:
        rates = self.context.setdefault("_rates", {})
        if obj.status == Label.Status.REQUEST and obj.group_id not in rates:
            rates[obj.group_id] = selectors.group_rate(group=obj.group)
        return selectors.label_eta_seconds(obj, self._counts(obj), rates.get(obj.group_id))

    @extend_schema_field(
        {
            "type": "object",
            "description": "How the label stands and, once accepted, why: the rule "
            "(posterior, vote or share), the acceptance rule (weighted or share), the "
            "players and matches counted, the posterior per attribute, and per counted "
            "player (numbered, not named) their attribute, weight and reliability. "
            "not_counted: matches stored but weighing nothing (players on probation).",
            "properties": {
                "rule": {"type": "string", "enum": ["posterior", "vote", "share"]},
                "acceptance": {"type": "string", "enum": ["weighted", "share"]},
                "accepted": {"type": "boolean"},
                "reason": {"type": "string"},
                "attribute": {"type": "string", "nullable": True},
                "confidence": {"type": "number"},
                "players": {"type": "integer"},
                "matches": {"type": "integer"},
                "posterior": {"type": "object", "additionalProperties": {"type": "number"}},
                "evidence": {
                    "type": "array",
                    "items": {
                        "type": "object",
                        "properties": {
                            "player": {"type": "integer"},
                            "attribute": {"type": "string"},
                            "weight": {"type": "number", "nullable": True},
                            "reliability": {"type": "number", "nullable": True},
                            "matches": {"type": "integer"},
                        },
                    },
                },
                "not_counted": {"type": "integer"},
            },
        }
    )
    def get_decision(self, obj: Label) -> dict:
        return selectors.label_decision_public(obj)
