"""The game API under ``/api/v1/game/`` — people signed in with a browser session only
(session authentication with CSRF; robot tokens get 403, anonymous callers 401/403).

``POST /game/sessions/``              a new session (body ``attribute_group`` optional)
``GET  /game/sessions/``              the caller's sessions (``?status=active``)
``GET  /game/sessions/{id}/``         one of them with the verified state (for resync)
``POST /game/sessions/{id}/moves/``   ``{seed, start, actions, digest}``: Proof of Play
``GET  /game/leaderboard/``           players by XP, then total score
``GET  /game/player/``                the caller's level, XP and unlocked boosters

A refused submission answers ``{detail, code, index, refusals, status}`` with 409 (session
finished, out of sync), 422 (does not replay) or 429 (too many actions for the time);
someone else's session is 404. See ``tilegame.services`` for the protocol.
"""

from __future__ import annotations

from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import OpenApiParameter, OpenApiResponse, extend_schema
from rest_framework import generics, mixins, status, viewsets
from rest_framework.decorators import action
from rest_framework.exceptions import NotFound, ValidationError
from rest_framework.response import Response
from rest_framework.views import APIView

from crowdplatform.accounts.permissions import IsWorker
from crowdplatform.labels.selectors import attribute_group_resolve
from tilegame import engine, selectors, services
from tilegame.models import GameSession
from tilegame.serializers import (
    LeaderboardEntrySerializer,
    MovesResultSerializer,
    MovesSerializer,
    PlayerSerializer,
    RefusalSerializer,
    SessionCreateSerializer,
    SessionListSerializer,
    SessionSerializer,
)


def _moves_result(outcome: services.MovesOutcome, player=None) -> dict:
    """The answer to a move submission, as :class:`MovesResultSerializer` describes it."""
    play = outcome.play
    stats = outcome.stats or selectors.player_stats(player or outcome.session.player)
    events: list[str] = []
    for result in outcome.results:
        events.extend(result["events"])
    return {
        "accepted": outcome.new_actions,
        "duplicate": outcome.duplicate,
        "actions_verified": play.actions_verified,
        "digest": play.digest,
        "status": outcome.session.status,
        "level": play.level,
        "level_info": engine.level_info(play.level),
        "phase": play.phase,
        "score": play.score,
        "total": play.total,
        "errors": play.errors,
        "matches": play.matches,
        "xp": play.xp,
        "xp_gained": outcome.xp_gained,
        "player_xp": stats.xp,
        "player_level": stats.level,
        "events": events,
    }


class GameSessionViewSet(mixins.ListModelMixin, mixins.RetrieveModelMixin, viewsets.GenericViewSet):
    permission_classes = [IsWorker]
    serializer_class = SessionSerializer
    lookup_value_regex = r"\d+"

    def get_queryset(self):
        if getattr(self, "swagger_fake_view", False):  # schema generation
            return GameSession.objects.none()
        status_filter = self.request.query_params.get("status") or None
        choices = [c[0] for c in GameSession.Status.choices]
        if status_filter is not None and status_filter not in choices:
            raise ValidationError({"status": [f"Choose one of {', '.join(choices)}."]})
        return selectors.sessions_of_player(player=self.request.user, status=status_filter)

    def get_object(self) -> GameSession:
        pk = str(self.kwargs.get("pk", ""))
        session = (
            selectors.session_of_player(player=self.request.user, session_id=int(pk))
            if pk.isascii() and pk.isdigit()
            else None
        )
        if session is None:
            raise NotFound()
        return session

    @extend_schema(
        parameters=[
            OpenApiParameter(
                "status", OpenApiTypes.STR, enum=[c[0] for c in GameSession.Status.choices]
            )
        ],
        responses=SessionListSerializer(many=True),
    )
    def list(self, request, *args, **kwargs):
        page = self.paginate_queryset(self.get_queryset())
        data = SessionListSerializer(page, many=True).data
        return self.get_paginated_response(data)

    @extend_schema(responses=SessionSerializer)
    def retrieve(self, request, *args, **kwargs):
        return Response(SessionSerializer(selectors.session_payload(self.get_object())).data)

    @extend_schema(
        request=SessionCreateSerializer,
        parameters=[OpenApiParameter("group", OpenApiTypes.STR, description="Group id or name")],
        responses={
            201: SessionSerializer,
            400: OpenApiResponse(description="Unknown or unplayable group"),
            409: OpenApiResponse(description="No playable group"),
        },
    )
    def create(self, request, *args, **kwargs):
        body = SessionCreateSerializer(data=request.data)
        body.is_valid(raise_exception=True)
        ref = body.validated_data.get("attribute_group") or request.query_params.get("group")
        group = None
        if ref:
            group = attribute_group_resolve(client=None, ref=ref)
            if group is None:
                raise ValidationError({"attribute_group": ["No such attribute group."]})
        session = services.game_session_create(player=request.user, group=group)
        data = SessionSerializer(selectors.session_payload(session)).data
        return Response(data, status=status.HTTP_201_CREATED)

    @extend_schema(
        request=MovesSerializer,
        responses={
            200: MovesResultSerializer,
            400: OpenApiResponse(description="Malformed body (per-field errors)"),
            404: OpenApiResponse(description="Not a session of the caller"),
            409: RefusalSerializer,
            422: RefusalSerializer,
            429: RefusalSerializer,
        },
    )
    @action(detail=True, methods=["post"])
    def moves(self, request, pk=None):
        body = MovesSerializer(data=request.data)
        body.is_valid(raise_exception=True)
        if not (str(pk).isascii() and str(pk).isdigit()):
            raise NotFound()
        data = body.validated_data
        outcome = services.game_moves_submit(
            session_id=int(pk),
            player=request.user,
            seed=data["seed"],
            start=data["start"],
            actions=data["actions"],
            digest=data["digest"],
        )  # a refusal is raised and answered by the exception handler (409/422/429)
        # already plain JSON values in MovesResultSerializer's shape (a test compares the
        # two); re-serialising them cost as much as recording a batch
        return Response(_moves_result(outcome, request.user))


class LeaderboardView(generics.ListAPIView):
    """Top players by XP, then total score (display names only)."""

    permission_classes = [IsWorker]
    serializer_class = LeaderboardEntrySerializer

    def get_queryset(self):
        return selectors.leaderboard()


class PlayerView(APIView):
    """The caller's game record: level, XP, unlocked boosters, rank."""

    permission_classes = [IsWorker]

    @extend_schema(responses=PlayerSerializer)
    def get(self, request):
        return Response(PlayerSerializer(selectors.player_profile(request.user)).data)
