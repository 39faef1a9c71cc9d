"""The robot-job API (robot clients only, token authentication), under /api/v1/robot-jobs/.

``GET  robot-jobs/``                 the robot's jobs, oldest first (``?status=``, ``?kind=``);
``GET  robot-jobs/{id}/``            one job;
``POST robot-jobs/claim/``           ``{claim_id, lease_seconds?, limit?, kinds?}`` → the
                                     claimed jobs (the same claim_id again: the same jobs);
``POST robot-jobs/{id}/progress/``   ``{claim_id?, progress}`` → the job (lease renewed);
``POST robot-jobs/{id}/outcome/``    ``{claim_id?, status: done|failed, outcome}`` → the job;
                                     the same outcome again is a 200 and changes nothing,
                                     another one a 409.

A robot sees only its own jobs: another robot's job is a 404, whatever the method, and
nothing changes. Unauthenticated calls get 401, people signed in with a session 403.
"""

from __future__ import annotations

from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import (
    OpenApiParameter,
    OpenApiResponse,
    extend_schema,
    extend_schema_view,
    inline_serializer,
)
from rest_framework import exceptions, mixins, serializers, status, viewsets
from rest_framework.decorators import action
from rest_framework.request import Request
from rest_framework.response import Response

from crowdplatform.accounts.permissions import IsRobotClient
from crowdplatform.accounts.selectors import robot_client_of
from crowdplatform.core.parsers import JSONParser
from robots.jobs import selectors, services
from robots.jobs.models import RobotJob
from robots.jobs.serializers import (
    RobotJobClaimCreateSerializer,
    RobotJobClaimSerializer,
    RobotJobOutcomeCreateSerializer,
    RobotJobProgressCreateSerializer,
    RobotJobSerializer,
)

_TAGS = ["robot jobs"]
_detail = inline_serializer("RobotJobDetail", fields={"detail": serializers.CharField()})
_conflict = inline_serializer(
    "RobotJobConflict",
    fields={
        "detail": serializers.CharField(),
        "code": serializers.CharField(
            help_text="cancelled | finished | not_claimed | lease_lost | outcome_conflict"
        ),
        "status": serializers.CharField(help_text="The job's status now."),
    },
)
_400 = OpenApiResponse(description="Invalid input; the body names the field.")
_401 = OpenApiResponse(_detail, description="No or an invalid token.")
_403 = OpenApiResponse(_detail, description="Not a robot client (a browser session).")
_404 = OpenApiResponse(_detail, description="No such job of this robot.")
_409 = OpenApiResponse(
    _conflict,
    description="The job is cancelled, finished (with another outcome), not claimed, or "
    "held by another claim; ``code`` says which.",
)


@extend_schema_view(
    list=extend_schema(
        tags=_TAGS,
        summary="The robot's jobs, oldest first",
        parameters=[
            OpenApiParameter("status", OpenApiTypes.STR, enum=RobotJob.Status.values),
            OpenApiParameter("kind", OpenApiTypes.STR, enum=RobotJob.Kind.values),
        ],
        responses={200: RobotJobSerializer(many=True), 400: _400, 401: _401, 403: _403},
    ),
    retrieve=extend_schema(
        tags=_TAGS,
        summary="One of the robot's jobs",
        responses={200: RobotJobSerializer, 401: _401, 403: _403, 404: _404},
    ),
)
class RobotJobViewSet(mixins.ListModelMixin, mixins.RetrieveModelMixin, viewsets.GenericViewSet):
    """Jobs the platform dispatched to this robot: poll, claim, report."""

    permission_classes = [IsRobotClient]
    serializer_class = RobotJobSerializer
    parser_classes = [JSONParser]  # the checked parser (depth limit, NUL/surrogates)

    @property
    def client(self):
        return robot_client_of(self.request)

    def get_queryset(self):
        if self.client is None:
            return RobotJob.objects.none()
        return selectors.jobs_of_client(client=self.client)

    def list(self, request: Request, *args, **kwargs) -> Response:
        wanted: dict[str, str | None] = {}
        for name, choices in (("status", RobotJob.Status.values), ("kind", RobotJob.Kind.values)):
            value = request.query_params.get(name) or None
            if value is not None and value not in choices:
                raise exceptions.ValidationError({name: [f"Choose one of {', '.join(choices)}."]})
            wanted[name] = value
        qs = selectors.jobs_of_client(client=self.client, **wanted)
        page = self.paginate_queryset(qs)
        return self.get_paginated_response(self.get_serializer(page, many=True).data)

    @extend_schema(
        tags=_TAGS,
        summary="Claim the oldest pending jobs under a lease (idempotent per claim_id)",
        request=RobotJobClaimCreateSerializer,
        responses={200: RobotJobClaimSerializer, 400: _400, 401: _401, 403: _403},
    )
    @action(detail=False, methods=["post"], url_path="claim")
    def claim(self, request: Request) -> Response:
        incoming = RobotJobClaimCreateSerializer(data=request.data)
        incoming.is_valid(raise_exception=True)
        data = incoming.validated_data
        jobs = services.job_claim(
            client=self.client,
            claim_id=data["claim_id"],
            lease_seconds=data.get("lease_seconds"),
            limit=data["limit"],
            kinds=data.get("kinds"),
            token=request.auth,
        )
        body = {"claim_id": data["claim_id"], "jobs": RobotJobSerializer(jobs, many=True).data}
        return Response(body, status=status.HTTP_200_OK)

    @extend_schema(
        tags=_TAGS,
        summary="Report progress on a held job (renews its lease)",
        request=RobotJobProgressCreateSerializer,
        responses={
            200: RobotJobSerializer,
            400: _400,
            401: _401,
            403: _403,
            404: _404,
            409: _409,
        },
    )
    @action(detail=True, methods=["post"], url_path="progress")
    def progress(self, request: Request, pk=None) -> Response:
        job = self.get_object()  # 404 before the body is looked at
        incoming = RobotJobProgressCreateSerializer(data=request.data)
        incoming.is_valid(raise_exception=True)
        data = incoming.validated_data
        job = services.job_progress(
            client=self.client,
            job_id=job.pk,
            progress=data["progress"],
            claim_id=data.get("claim_id"),
        )
        return Response(RobotJobSerializer(job).data)

    @extend_schema(
        tags=_TAGS,
        summary="Report the outcome of a held job: done or failed (final, idempotent)",
        request=RobotJobOutcomeCreateSerializer,
        responses={
            200: RobotJobSerializer,
            400: _400,
            401: _401,
            403: _403,
            404: _404,
            409: _409,
        },
    )
    @action(detail=True, methods=["post"], url_path="outcome")
    def outcome(self, request: Request, pk=None) -> Response:
        job = self.get_object()
        incoming = RobotJobOutcomeCreateSerializer(data=request.data)
        incoming.is_valid(raise_exception=True)
        data = incoming.validated_data
        job, _ = services.job_finish(
            client=self.client,
            job_id=job.pk,
            status=data["status"],
            outcome=data.get("outcome"),
            claim_id=data.get("claim_id"),
        )
        return Response(RobotJobSerializer(job).data)
