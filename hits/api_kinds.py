"""Robot REST for the outline, group and grade kinds (robot clients only, own objects only).

* ``POST /api/v1/campaigns/grading/`` -- a grade campaign over a list of items, dealt into
  sets so every item is shown ``repeats`` times, never twice in one set
  (:func:`hits.services.grading.grading_campaign_create`);
* ``GET /api/v1/campaigns/{id}/consensus/`` -- the campaign's consensus, by kind: outline
  -> a COCO instances document with RLE masks (and the objects per image); group -> the
  clusters of every HIT and over the whole campaign; grade -> the mean grades, winners
  and unusable groups. Items a supervisor decided count with the decided answer only;
* ``POST /api/v1/pipelines/``, ``GET /api/v1/pipelines/`` and ``/{id}/`` -- *outline these
  images, group the consensus masks, return the clusters* (:mod:`hits.services.pipelines`).

Outline and group campaigns themselves are made with ``POST /api/v1/campaigns/`` (kinds
``outline`` and ``group``, payloads naming the client's images). Another client's campaign
or pipeline is a 404; events come through the webhooks app (``campaign.finished``,
``assignment.submitted``, ``pipeline.finished``).
"""

from __future__ import annotations

from collections import defaultdict
from datetime import timedelta
from decimal import Decimal
from typing import Any

from django.shortcuts import get_object_or_404
from drf_spectacular.utils import OpenApiResponse, extend_schema
from rest_framework import serializers, status
from rest_framework.request import Request
from rest_framework.response import Response
from rest_framework.views import APIView

from crowdplatform.accounts.permissions import IsRobotClient
from crowdplatform.accounts.selectors import robot_client_of
from crowdplatform.core import http
from crowdplatform.core.api import Pagination, RejectUnknownFields

from .kinds import get_kind
from .kinds.group import clean_config as group_config_clean
from .kinds.group import group_consensus
from .models import HIT, Adjudication, Assignment, Campaign, Pipeline
from .selectors import campaigns_of_client, campaigns_with_progress
from .serializers import CampaignSerializer
from .services.grading import grading_campaign_create, grading_results
from .services.outline import outline_campaign_coco
from .services.pipelines import pipeline_create

_BAD = OpenApiResponse(description="Invalid input; the body names the field.")
_MISSING = OpenApiResponse(description="No such object of this client.")
DAY = 86400


def _check_callback(value: str) -> str:
    if value:
        try:
            http.url_check(value, field="callback_url")
        except http.UrlRejected as exc:
            raise serializers.ValidationError(str(exc)) from None
    return value


class GradingCreateSerializer(RejectUnknownFields, serializers.Serializer):
    items = serializers.ListField(
        child=serializers.JSONField(),
        min_length=4,
        max_length=5000,
        help_text='Grade items {"id", "kind": "image"|"animation"|"video"|"grid", "url"|"grid", '
        '"group"?}.',
    )
    set_size = serializers.IntegerField(min_value=4, max_value=10, default=4)
    repeats = serializers.IntegerField(min_value=1, max_value=10, default=3)
    seed = serializers.IntegerField(required=False, allow_null=True, default=None)
    within_groups = serializers.BooleanField(default=True)
    unusable_below = serializers.FloatField(min_value=1, max_value=10, default=6.0)
    title = serializers.CharField(max_length=200, default="Grade these")
    reward = serializers.DecimalField(
        max_digits=8, decimal_places=2, min_value=Decimal(0), max_value=Decimal(100), default=None
    )
    assignments_per_hit = serializers.IntegerField(min_value=1, max_value=100, default=1)
    assignment_duration_seconds = serializers.IntegerField(
        min_value=30, max_value=7 * DAY, default=15 * 60
    )
    lifetime_seconds = serializers.IntegerField(min_value=60, max_value=365 * DAY, default=7 * DAY)
    publish = serializers.BooleanField(default=False)
    callback_url = serializers.URLField(
        required=False, allow_blank=True, default="", max_length=500
    )

    def validate_callback_url(self, value: str) -> str:
        return _check_callback(value)

    def to_service_kwargs(self) -> dict[str, Any]:
        d = dict(self.validated_data)
        out = {
            "items": d["items"],
            "set_size": d["set_size"],
            "repeats": d["repeats"],
            "seed": d["seed"],
            "within_groups": d["within_groups"],
            "unusable_below": d["unusable_below"],
            "title": d["title"],
            "assignments_per_hit": d["assignments_per_hit"],
            "assignment_duration": timedelta(seconds=d["assignment_duration_seconds"]),
            "lifetime": timedelta(seconds=d["lifetime_seconds"]),
            "publish": d["publish"],
            "callback_url": d["callback_url"],
        }
        if d.get("reward") is not None:
            out["reward"] = d["reward"]
        return out


class ConsensusSerializer(serializers.Serializer):
    campaign = serializers.IntegerField()
    kind = serializers.CharField()
    status = serializers.CharField()
    adjudicated = serializers.ListField(
        child=serializers.IntegerField(),
        help_text="HITs a supervisor decided (their answer counts).",
    )
    coco = serializers.JSONField(
        allow_null=True, help_text="outline: COCO instances, segmentation as compressed RLE."
    )
    clusters = serializers.JSONField(
        allow_null=True,
        help_text="group: clusters over every HIT's answers, crop ids taken as global (as the "
        "pipeline's mask:<image>:<n>); each HIT's own clusters are in hits[].aggregate.",
    )
    winners = serializers.JSONField(allow_null=True, help_text="grade: group -> best item.")
    unusable = serializers.JSONField(
        allow_null=True, help_text="grade: groups whose best mean is below unusable_below."
    )
    items = serializers.JSONField(
        allow_null=True, help_text="grade: item -> mean, interval, Bradley-Terry strength."
    )
    hits = serializers.JSONField(help_text="Per HIT: hit_id and the kind's aggregate.")


class PipelineCreateSerializer(RejectUnknownFields, serializers.Serializer):
    image_ids = serializers.ListField(
        child=serializers.IntegerField(min_value=1), min_length=1, max_length=500
    )
    title = serializers.CharField(max_length=150, required=False, default="")
    outline_config = serializers.JSONField(required=False, default=dict)
    group_config = serializers.JSONField(required=False, default=dict)
    outline = serializers.JSONField(
        required=False,
        default=dict,
        help_text="Outline campaign fields: reward, assignments_per_hit, assignment_minutes, "
        "lifetime_days, auto_approval_days.",
    )
    group = serializers.JSONField(required=False, default=dict, help_text="As outline.")
    callback_url = serializers.URLField(
        required=False,
        allow_blank=True,
        default="",
        max_length=500,
        help_text="Where pipeline.finished is POSTed (and the stages' campaign events).",
    )

    def validate_callback_url(self, value: str) -> str:
        return _check_callback(value)


class PipelineSerializer(serializers.ModelSerializer):
    stage = serializers.CharField(read_only=True, help_text="outline | group | done")
    status = serializers.CharField(read_only=True, help_text="running | done | failed")

    class Meta:
        model = Pipeline
        fields = [
            "id",
            "title",
            "stage",
            "status",
            "image_ids",
            "settings",
            "outline_campaign",
            "group_campaign",
            "crops",
            "clusters",
            "callback_url",
            "error",
            "created_at",
            "updated_at",
        ]
        read_only_fields = fields


# --------------------------------------------------------------------------- views


class GradingCampaignCreate(APIView):
    permission_classes = [IsRobotClient]

    @extend_schema(
        tags=["campaigns"],
        summary="Create a grade campaign from a list of items",
        request=GradingCreateSerializer,
        responses={201: CampaignSerializer, 400: _BAD},
    )
    def post(self, request: Request) -> Response:
        incoming = GradingCreateSerializer(data=request.data)
        incoming.is_valid(raise_exception=True)
        client = robot_client_of(request)
        campaign = grading_campaign_create(owner_client=client, **incoming.to_service_kwargs())
        fresh = campaigns_with_progress(campaigns_of_client(client=client)).get(pk=campaign.pk)
        return Response(CampaignSerializer(fresh).data, status=status.HTTP_201_CREATED)


def _decided(campaign: Campaign) -> dict[int, Adjudication]:
    return {a.hit_id: a for a in Adjudication.objects.filter(campaign=campaign)}


def _answers_by_hit(campaign: Campaign, decided: dict[int, Adjudication]) -> dict[int, list]:
    """Approved answers per plain HIT; a decided HIT has its decided answer only."""
    rows = (
        Assignment.objects.filter(
            hit__campaign=campaign, hit__is_gold=False, status=Assignment.Status.APPROVED
        )
        .order_by("submitted_at", "id")
        .values_list("hit_id", "answer")
    )
    out: dict[int, list] = defaultdict(list)
    for hit_id, answer in rows:
        out[hit_id].append(answer)
    for hit_id, adjudication in decided.items():
        out[hit_id] = [adjudication.answer] if adjudication.answer is not None else []
    return out


def campaign_consensus(campaign: Campaign) -> dict[str, Any]:
    """The body of ``GET campaigns/{id}/consensus/`` (module doc)."""
    decided = _decided(campaign)
    body: dict[str, Any] = {
        "campaign": campaign.pk,
        "kind": campaign.kind,
        "status": campaign.status,
        "adjudicated": sorted(decided),
        "coco": None,
        "clusters": None,
        "winners": None,
        "unusable": None,
        "items": None,
        "hits": [],
    }
    kind = get_kind(campaign.kind)
    answers = _answers_by_hit(campaign, decided)
    if campaign.kind == "grade":
        results = grading_results(campaign, statuses=("approved",))
        body.update(
            winners=results["winners"], unusable=results["unusable"], items=results["items"]
        )
        return body
    hits = HIT.objects.filter(campaign=campaign, is_gold=False).order_by("id")
    for hit in hits:
        given = answers.get(hit.pk, [])
        body["hits"].append(
            {
                "hit_id": hit.pk,
                "aggregate": kind.aggregate(hit.payload, given, config=campaign.config)
                if given
                else None,
            }
        )
    if campaign.kind == "outline":
        body["coco"] = outline_campaign_coco(campaign=campaign, segmentation="rle")
    elif campaign.kind == "group":
        every = [a for hit_answers in answers.values() for a in hit_answers]
        cfg = group_config_clean(campaign.config)
        body["clusters"] = group_consensus(every, min_size=cfg["min_size"])["clusters"]
    return body


class CampaignConsensus(APIView):
    permission_classes = [IsRobotClient]

    @extend_schema(
        tags=["campaigns"],
        summary="The campaign's consensus: COCO RLE masks, clusters, or winners and unusable",
        responses={200: ConsensusSerializer, 404: _MISSING},
    )
    def get(self, request: Request, pk: int) -> Response:
        campaign = get_object_or_404(campaigns_of_client(client=robot_client_of(request)), pk=pk)
        return Response(ConsensusSerializer(campaign_consensus(campaign)).data)


class PipelineList(APIView):
    permission_classes = [IsRobotClient]
    pagination_class = Pagination  # the schema then shows the paged envelope and parameters

    @extend_schema(
        tags=["pipelines"],
        summary="The client's pipelines, newest first (paginated)",
        responses=PipelineSerializer(many=True),
    )
    def get(self, request: Request) -> Response:
        rows = Pipeline.objects.filter(owner_client=robot_client_of(request)).order_by(
            "-created_at", "-id"
        )
        paginator = Pagination()
        page = paginator.paginate_queryset(rows, request, view=self)
        return paginator.get_paginated_response(PipelineSerializer(page, many=True).data)

    @extend_schema(
        tags=["pipelines"],
        summary="Outline these images, group the consensus masks, return the clusters",
        request=PipelineCreateSerializer,
        responses={201: PipelineSerializer, 400: _BAD},
    )
    def post(self, request: Request) -> Response:
        incoming = PipelineCreateSerializer(data=request.data)
        incoming.is_valid(raise_exception=True)
        pipeline = pipeline_create(owner_client=robot_client_of(request), **incoming.validated_data)
        return Response(PipelineSerializer(pipeline).data, status=status.HTTP_201_CREATED)


class PipelineDetail(APIView):
    permission_classes = [IsRobotClient]

    @extend_schema(
        tags=["pipelines"],
        summary="One pipeline: stage, campaigns, crops and (when done) the clusters",
        responses={200: PipelineSerializer, 404: _MISSING},
    )
    def get(self, request: Request, pk: int) -> Response:
        pipeline = get_object_or_404(
            Pipeline.objects.filter(owner_client=robot_client_of(request)), pk=pk
        )
        return Response(PipelineSerializer(pipeline).data)
