"""The imitation API (robot clients and staff): goal inference, candidates, training.

* ``POST /api/v1/imitation/infer/`` -- class and part marginals and the MPE of a grid;
* ``POST /api/v1/imitation/candidates/`` -- the three candidates (d, sd, vd) to imitate
  (always by the hand-set d: the learned difficulty is used by imitation requests);
* ``POST /api/v1/imitation/train/`` -- enqueue a new goal model version (202; throttled,
  see :class:`TrainRateThrottle`);
* ``GET /api/v1/imitation/models/`` and ``.../models/<version>/`` -- versions and metrics.

Inference and candidates answer 409 while no goal model has been trained.
"""

from __future__ import annotations

from django.conf import settings
from django.urls import reverse
from drf_spectacular.utils import OpenApiResponse, extend_schema, inline_serializer
from rest_framework import generics, serializers, status
from rest_framework.request import Request
from rest_framework.response import Response
from rest_framework.views import APIView

from crowdplatform.accounts.permissions import IsRobotClientOrStaff
from crowdplatform.accounts.selectors import robot_client_of
from crowdplatform.accounts.throttles import (
    AnonRateThrottle,
    CallerRateThrottle,
    UserRateThrottle,
)
from robots.learning import selectors, services
from robots.learning.serializers import (
    CandidatesRequestSerializer,
    CandidatesResponseSerializer,
    GoalModelVersionSerializer,
    InferRequestSerializer,
    InferResponseSerializer,
    TrainRequestSerializer,
)

_detail = inline_serializer("ImitationDetail", fields={"detail": serializers.CharField()})
_NO_MODEL = OpenApiResponse(_detail, description="No goal model has been trained yet.")
_BAD = OpenApiResponse(description="Invalid input; the body names the field (e.g. grid).")
_TAGS = ["imitation"]


def _conflict(exc: Exception) -> Response:
    return Response({"detail": str(exc)}, status=status.HTTP_409_CONFLICT)


class InferView(APIView):
    permission_classes = [IsRobotClientOrStaff]
    serializer_class = InferRequestSerializer

    @extend_schema(
        tags=_TAGS,
        summary="Infer the goal (class and part names) of a model",
        request=InferRequestSerializer,
        responses={200: InferResponseSerializer, 400: _BAD, 409: _NO_MODEL},
    )
    def post(self, request: Request) -> Response:
        incoming = InferRequestSerializer(data=request.data)
        incoming.is_valid(raise_exception=True)
        try:
            result = services.goal_infer(**incoming.validated_data)
        except services.NoServingModel as exc:
            return _conflict(exc)
        return Response(InferResponseSerializer(result).data)


class CandidatesView(APIView):
    permission_classes = [IsRobotClientOrStaff]
    serializer_class = CandidatesRequestSerializer

    @extend_schema(
        tags=_TAGS,
        summary="Three candidate models to imitate (by d, sd and vd)",
        request=CandidatesRequestSerializer,
        responses={
            200: CandidatesResponseSerializer,
            400: _BAD,
            404: OpenApiResponse(_detail, description="No demonstrations of that class."),
            409: _NO_MODEL,
        },
    )
    def post(self, request: Request) -> Response:
        incoming = CandidatesRequestSerializer(data=request.data)
        incoming.is_valid(raise_exception=True)
        try:
            result = services.candidates_find(**incoming.validated_data)
        except services.NoServingModel as exc:
            return _conflict(exc)
        except services.NoDemonstrationsOfClass as exc:
            return Response({"detail": str(exc)}, status=status.HTTP_404_NOT_FOUND)
        return Response(CandidatesResponseSerializer(result).data)


class TrainRateThrottle(UserRateThrottle):
    """Training is the one costly call a robot client can make: a few per hour per caller
    (``IMITATION_TRAIN_THROTTLE``, default 12/hour). Over it: 429 with ``Retry-After``."""

    scope = "imitation_train"

    def get_rate(self) -> str:
        return str(settings.IMITATION_TRAIN_THROTTLE)


class TrainView(APIView):
    permission_classes = [IsRobotClientOrStaff]
    serializer_class = TrainRequestSerializer
    throttle_classes = [AnonRateThrottle, CallerRateThrottle, TrainRateThrottle]

    @extend_schema(
        tags=_TAGS,
        summary="Train a new goal model version in the background",
        request=TrainRequestSerializer,
        responses={202: GoalModelVersionSerializer, 400: _BAD},
    )
    def post(self, request: Request) -> Response:
        incoming = TrainRequestSerializer(data=request.data)
        incoming.is_valid(raise_exception=True)
        campaign_ids = incoming.validated_data.get("campaign_ids")
        if campaign_ids is not None:
            if robot_client_of(request) is not None:
                return Response(
                    {
                        "campaign_ids": [
                            "Only staff may choose campaigns; robot clients train on all "
                            "build campaigns (omit campaign_ids)."
                        ]
                    },
                    status=status.HTTP_400_BAD_REQUEST,
                )
            unknown = selectors.unknown_build_campaigns(campaign_ids)
            if unknown:
                return Response(
                    {"campaign_ids": [f"Not build campaigns: {', '.join(map(str, unknown))}."]},
                    status=status.HTTP_400_BAD_REQUEST,
                )
        version = services.goal_model_training_request(
            campaign_ids=campaign_ids,
            specified=incoming.validated_data["specified"],
            requested_by=None if robot_client_of(request) else request.user,
            requested_by_client=robot_client_of(request),
        )
        version.refresh_from_db(
            fields=["status", "training_size", "metrics", "error", "trained_at"]
        )
        body = GoalModelVersionSerializer(
            version, context={"serving_id": selectors.serving_version_id()}
        ).data
        location = reverse("imitation-model-detail", kwargs={"version": version.version})
        return Response(body, status=status.HTTP_202_ACCEPTED, headers={"Location": location})


@extend_schema(tags=_TAGS, summary="Goal model versions, newest first, with their metrics")
class ModelListView(generics.ListAPIView):
    permission_classes = [IsRobotClientOrStaff]
    serializer_class = GoalModelVersionSerializer

    def get_queryset(self):
        return selectors.goal_model_versions()

    def get_serializer_context(self):
        return {**super().get_serializer_context(), "serving_id": selectors.serving_version_id()}


@extend_schema(tags=_TAGS, summary="One goal model version and its metrics")
class ModelDetailView(generics.RetrieveAPIView):
    permission_classes = [IsRobotClientOrStaff]
    serializer_class = GoalModelVersionSerializer
    lookup_field = "version"

    def get_queryset(self):
        return selectors.goal_model_versions()

    def get_serializer_context(self):
        return {**super().get_serializer_context(), "serving_id": selectors.serving_version_id()}
