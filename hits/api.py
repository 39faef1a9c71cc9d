"""Robot REST API for campaigns (robot clients only; a client sees only its own campaigns).

* ``POST /api/v1/campaigns/`` -- create a campaign with its HITs (validated by the kind;
  400 naming the field, e.g. ``payloads[3].cells``), optionally published at once; with a
  ``callback_url`` the client is told of submitted assignments and of the campaign's end
  (webhooks ``assignment.submitted`` and ``campaign.finished``, :mod:`hits.events`);
* ``GET /api/v1/campaigns/`` and ``/{id}/`` -- campaigns with their progress;
* ``POST /api/v1/campaigns/{id}/publish/``, ``/pause/``, ``/finish/``;
* ``GET /api/v1/campaigns/{id}/results/`` -- approved answers per HIT and the kind's
  aggregate (paginated by HIT; ``?include_gold=1`` adds the gold HITs).

Another client's campaign is a 404; no token is a 401; a browser session is a 403. Domain
errors (a refused transition) are answered by the one exception handler
(``crowdplatform.core.api``): 409 ``{"detail", "code"}``.
"""

from __future__ import annotations

from django.db.models import Prefetch
from drf_spectacular.utils import OpenApiParameter, OpenApiResponse, extend_schema
from rest_framework import mixins, status, viewsets
from rest_framework.decorators import action
from rest_framework.request import Request
from rest_framework.response import Response

from crowdplatform.accounts.permissions import IsRobotClient
from crowdplatform.accounts.selectors import robot_client_of
from crowdplatform.core.api import Pagination

from .kinds import get_kind
from .models import HIT, Assignment, Campaign
from .selectors import campaigns_of_client, campaigns_with_progress, progress_of
from .serializers import (
    CampaignCreateSerializer,
    CampaignResultsSerializer,
    CampaignSerializer,
    DetailSerializer,
)
from .services import (
    campaign_create,
    campaign_finish,
    campaign_pause,
    campaign_publish,
)
from .services.supervision import hit_result_with_adjudication

_TAGS = ["campaigns"]
_BAD = OpenApiResponse(description="Invalid input; the body names the field.")
_CONFLICT = OpenApiResponse(DetailSerializer, description="The campaign cannot do that now.")


@extend_schema(tags=_TAGS)
class CampaignViewSet(
    mixins.CreateModelMixin,
    mixins.ListModelMixin,
    mixins.RetrieveModelMixin,
    viewsets.GenericViewSet,
):
    permission_classes = [IsRobotClient]
    serializer_class = CampaignSerializer

    def get_queryset(self):
        client = robot_client_of(self.request)
        return (
            campaigns_with_progress(campaigns_of_client(client=client))
            .prefetch_related("requirements__qualification_type")
            .order_by("-created_at", "-id")
        )

    def _detail(self, campaign: Campaign) -> Response:
        fresh = self.get_queryset().get(pk=campaign.pk)
        return Response(CampaignSerializer(fresh).data)

    @extend_schema(
        summary="Create a campaign with its HITs",
        request=CampaignCreateSerializer,
        responses={201: CampaignSerializer, 400: _BAD},
    )
    def create(self, request: Request, *args, **kwargs) -> Response:
        incoming = CampaignCreateSerializer(data=request.data)
        incoming.is_valid(raise_exception=True)
        campaign = campaign_create(
            **incoming.to_service_kwargs(owner_client=robot_client_of(request))
        )
        response = self._detail(campaign)
        response.status_code = status.HTTP_201_CREATED
        return response

    @extend_schema(summary="The client's campaigns, newest first, with progress")
    def list(self, request: Request, *args, **kwargs) -> Response:
        return super().list(request, *args, **kwargs)

    @extend_schema(summary="One campaign with its progress")
    def retrieve(self, request: Request, *args, **kwargs) -> Response:
        return super().retrieve(request, *args, **kwargs)

    def _transition(self, service) -> Response:
        """A refused transition raises CampaignStateError: the exception handler answers
        409 ``{"detail", "code"}``."""
        campaign = self.get_object()
        service(campaign=campaign)
        return self._detail(campaign)

    @extend_schema(
        summary="Publish (or resume) a campaign",
        request=None,
        responses={200: CampaignSerializer, 409: _CONFLICT},
    )
    @action(detail=True, methods=["post"])
    def publish(self, request: Request, pk=None) -> Response:
        return self._transition(campaign_publish)

    @extend_schema(summary="Pause a published campaign", request=None, responses=CampaignSerializer)
    @action(detail=True, methods=["post"])
    def pause(self, request: Request, pk=None) -> Response:
        return self._transition(campaign_pause)

    @extend_schema(summary="Finish a campaign for good", request=None, responses=CampaignSerializer)
    @action(detail=True, methods=["post"])
    def finish(self, request: Request, pk=None) -> Response:
        return self._transition(campaign_finish)

    @extend_schema(
        summary="Approved answers per HIT and the kind's aggregate",
        parameters=[
            OpenApiParameter("include_gold", bool, description="Also list the gold HITs."),
            OpenApiParameter("page", int),
            OpenApiParameter("page_size", int),
        ],
        responses=CampaignResultsSerializer,
    )
    @action(detail=True, methods=["get"], pagination_class=Pagination)
    def results(self, request: Request, pk=None) -> Response:
        campaign = self.get_object()
        kind = get_kind(campaign.kind)
        approved = Assignment.objects.filter(status=Assignment.Status.APPROVED).order_by(
            "reviewed_at", "id"
        )
        hits = (
            HIT.objects.filter(campaign=campaign)
            .select_related("adjudication")
            .prefetch_related(Prefetch("assignments", queryset=approved, to_attr="approved"))
        )
        if request.query_params.get("include_gold") not in ("1", "true", "yes"):
            hits = hits.filter(is_gold=False)
        paginator = Pagination()
        page = paginator.paginate_queryset(hits.order_by("id"), request, view=self)
        rows = []
        for hit in page or []:
            answers = [a.answer for a in hit.approved]
            aggregate, adjudication = hit_result_with_adjudication(
                hit,
                kind.aggregate(hit.payload, answers, config=campaign.config) if answers else None,
            )
            rows.append(
                {
                    "hit_id": hit.pk,
                    "payload": hit.payload,
                    "is_gold": hit.is_gold,
                    "answers": [
                        {
                            "assignment_id": a.pk,
                            "worker_id": a.worker_id,
                            "answer": a.answer,
                            "submitted_at": a.submitted_at,
                            "approved_at": a.reviewed_at,
                        }
                        for a in hit.approved
                    ],
                    "aggregate": aggregate,
                    "adjudication": adjudication,
                }
            )
        body = {
            "campaign": campaign.pk,
            "kind": campaign.kind,
            "status": campaign.status,
            "progress": progress_of(campaign),
            "count": paginator.page.paginator.count,
            "next": paginator.get_next_link(),
            "previous": paginator.get_previous_link(),
            "results": rows,
        }
        return Response(CampaignResultsSerializer(body).data)
