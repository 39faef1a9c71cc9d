"""Serializers of the game API: inputs validate every field; outputs list their fields."""

from __future__ import annotations

from rest_framework import serializers

from crowdplatform.core.api import RejectUnknownFields
from tilegame import conf, engine

# No session gets anywhere near this many actions; a larger ``start`` could not even be
# stored with a refusal (it was a 500 before this bound).
MAX_START = 1_000_000_000


class SessionCreateSerializer(RejectUnknownFields, serializers.Serializer):
    attribute_group = serializers.CharField(
        required=False,
        max_length=64,
        help_text="Group id or platform group name; default: a random playable group.",
    )


class MovesSerializer(RejectUnknownFields, serializers.Serializer):
    seed = serializers.IntegerField(min_value=0, max_value=2**32 - 1)
    start = serializers.IntegerField(
        min_value=0,
        max_value=MAX_START,
        help_text="Index of the first action in the session's action log.",
    )
    actions = serializers.ListField(
        child=serializers.DictField(), allow_empty=True, help_text="Engine actions, in order."
    )
    digest = serializers.RegexField(
        r"^[0-9a-f]{64}\Z", help_text="The client's state digest after these actions."
    )

    def validate_actions(self, value):
        limit = conf.max_actions_per_batch()
        if len(value) > limit:
            raise serializers.ValidationError(f"Send at most {limit} actions at once.")
        return normalised_actions(value)


def normalised_actions(actions: list) -> list:
    """The actions as they are stored: integral floats as integers (``3.0`` is ``3``); a
    number that is not an integer is a 400 naming the action."""
    out = []
    for k, action in enumerate(actions):
        try:
            out.append(engine.normalise_action(action))
        except engine.ReplayError as exc:
            raise serializers.ValidationError(f"Action {k}: {exc.detail}.") from exc
    return out


class AtlasSerializer(serializers.Serializer):
    url = serializers.CharField()
    tile_size = serializers.IntegerField()
    columns = serializers.IntegerField()
    rows = serializers.IntegerField()
    width = serializers.IntegerField()
    height = serializers.IntegerField()


class BoardSerializer(serializers.Serializer):
    columns = serializers.IntegerField()
    rows = serializers.IntegerField()


class TileSerializer(serializers.Serializer):
    attribute = serializers.CharField(required=False, help_text="Known tiles.")
    token = serializers.CharField(required=False, help_text="Unknown tiles: opaque.")


class LevelInfoSerializer(serializers.Serializer):
    level = serializers.IntegerField()
    target = serializers.IntegerField()
    error_limit = serializers.IntegerField()
    training = serializers.BooleanField()
    boosters = serializers.DictField(child=serializers.IntegerField())


class MoveBudgetSerializer(serializers.Serializer):
    burst = serializers.IntegerField(help_text="The most new actions one batch may hold.")
    per_second = serializers.FloatField(help_text="How fast the budget refills.")
    available = serializers.IntegerField(help_text="New actions the budget holds now.")


class SessionSerializer(serializers.Serializer):
    id = serializers.IntegerField()
    status = serializers.CharField()
    attribute_group = serializers.CharField()
    seed = serializers.IntegerField()
    start_level = serializers.IntegerField()
    board = BoardSerializer()
    tiles = TileSerializer(many=True)
    attributes = serializers.ListField(child=serializers.CharField())
    atlas = AtlasSerializer()
    level = serializers.IntegerField()
    level_info = LevelInfoSerializer()
    target = serializers.IntegerField()
    error_limit = serializers.IntegerField()
    boosters = serializers.DictField(child=serializers.IntegerField())
    phase = serializers.IntegerField(help_text="0 playing, 1 level cleared, 2 game over")
    score = serializers.IntegerField()
    total = serializers.IntegerField()
    errors = serializers.IntegerField()
    matches = serializers.IntegerField()
    xp = serializers.IntegerField()
    refusals = serializers.IntegerField()
    actions_verified = serializers.IntegerField()
    digest = serializers.CharField()
    move_budget = MoveBudgetSerializer()
    state = serializers.DictField(help_text="The verified engine state (resync from it).")
    created_at = serializers.DateTimeField()


class SessionListSerializer(serializers.Serializer):
    id = serializers.IntegerField(source="pk")
    status = serializers.CharField()
    attribute_group = serializers.CharField(source="attribute_group.name")
    level = serializers.IntegerField()
    total = serializers.IntegerField()
    actions_verified = serializers.IntegerField()
    created_at = serializers.DateTimeField()


class MovesResultSerializer(serializers.Serializer):
    accepted = serializers.IntegerField(help_text="New actions verified by this call.")
    duplicate = serializers.BooleanField(help_text="Everything sent was already verified.")
    actions_verified = serializers.IntegerField()
    digest = serializers.CharField()
    status = serializers.CharField()
    level = serializers.IntegerField()
    level_info = LevelInfoSerializer()
    phase = serializers.IntegerField()
    score = serializers.IntegerField()
    total = serializers.IntegerField()
    errors = serializers.IntegerField()
    matches = serializers.IntegerField()
    xp = serializers.IntegerField(help_text="XP earned in this session.")
    xp_gained = serializers.IntegerField()
    player_xp = serializers.IntegerField()
    player_level = serializers.IntegerField()
    events = serializers.ListField(child=serializers.CharField())


class RefusalSerializer(serializers.Serializer):
    detail = serializers.CharField()
    code = serializers.CharField()
    index = serializers.IntegerField(allow_null=True)
    refusals = serializers.IntegerField()
    status = serializers.CharField()


class LeaderboardEntrySerializer(serializers.Serializer):
    rank = serializers.IntegerField()
    display_name = serializers.SerializerMethodField()
    xp = serializers.IntegerField()
    level = serializers.IntegerField()
    total_score = serializers.IntegerField()
    best_score = serializers.IntegerField()
    games = serializers.IntegerField()

    def get_display_name(self, obj) -> str:
        from tilegame.selectors import display_name

        return display_name(obj.player)


class PlayerSerializer(serializers.Serializer):
    display_name = serializers.CharField()
    level = serializers.IntegerField()
    xp = serializers.IntegerField()
    games = serializers.IntegerField()
    total_score = serializers.IntegerField()
    best_score = serializers.IntegerField()
    images_labelled = serializers.IntegerField(
        help_text="Unknown tiles the player has matched (every kind alike)."
    )
    boosters = serializers.DictField(child=serializers.IntegerField())
    next_start_level = serializers.IntegerField()
    rank = serializers.IntegerField(allow_null=True)
