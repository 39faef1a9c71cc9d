"""The robot REST API of the label system (robot clients only, token authentication).

``/api/v1/images/``                        POST (multipart ``file``) → 201 new / 200 known;
                                           GET list and detail of the client's images.
``/api/v1/label-requests/``                POST, GET (``?status=``, ``?attribute_group=``).
``/api/v1/label-requests/{id}/``           GET with statistics; DELETE withdraws (204;
                                           409 when already accepted).
``/api/v1/attribute-groups/``              GET platform groups and the client's own; POST
                                           (verified clients only, else 403).
``/api/v1/attribute-groups/{id}/labels/``  GET/POST ground truth of the client's own group
                                           (POST: verified owner only).

A client sees only its own objects: anything else is 404. Unauthenticated calls get 401,
people signed in with a browser session 403.
"""

from __future__ import annotations

from django.core.exceptions import ValidationError as DjangoValidationError
from drf_spectacular.types import OpenApiTypes
from drf_spectacular.utils import OpenApiParameter, OpenApiResponse, extend_schema
from rest_framework import exceptions, mixins, status, viewsets
from rest_framework.decorators import action
from rest_framework.response import Response

from crowdplatform.accounts.permissions import IsRobotClient, IsVerifiedRobotClient
from crowdplatform.accounts.selectors import robot_client_of
from crowdplatform.core.parsers import FormParser, JSONParser, MultiPartParser
from crowdplatform.labels import selectors, services
from crowdplatform.labels.models import AttributeGroup, Label
from crowdplatform.labels.serializers import (
    AttributeGroupCreateSerializer,
    AttributeGroupSerializer,
    GroundTruthCreateSerializer,
    GroundTruthSerializer,
    ImageSerializer,
    ImageUploadSerializer,
    LabelRequestCreateSerializer,
    LabelRequestSerializer,
    unknown_group_message,
)
from crowdplatform.media.models import Image


def _drf_validation(exc: DjangoValidationError) -> exceptions.ValidationError:
    if hasattr(exc, "error_dict"):
        return exceptions.ValidationError(exc.message_dict)
    return exceptions.ValidationError({"non_field_errors": exc.messages})


class RobotViewSet(viewsets.GenericViewSet):
    permission_classes = [IsRobotClient]

    @property
    def client(self):
        return robot_client_of(self.request)

    def get_serializer_context(self):
        context = super().get_serializer_context()
        context["client"] = self.client
        return context


class ImageViewSet(mixins.ListModelMixin, mixins.RetrieveModelMixin, RobotViewSet):
    """Images the client uploaded (stored once per SHA-256)."""

    serializer_class = ImageSerializer
    parser_classes = [MultiPartParser, FormParser]

    def get_queryset(self):
        if self.client is None:
            return Image.objects.none()
        return selectors.images_of_client(client=self.client)

    @extend_schema(
        request={"multipart/form-data": ImageUploadSerializer},
        responses={
            201: OpenApiResponse(ImageSerializer, description="A new image for this client."),
            200: OpenApiResponse(ImageSerializer, description="The client had it already."),
        },
    )
    def create(self, request, *args, **kwargs):
        upload = ImageUploadSerializer(data=request.data)
        upload.is_valid(raise_exception=True)
        try:
            image, created = services.image_store(
                upload=upload.validated_data["file"], client=self.client
            )
        except DjangoValidationError as exc:
            raise _drf_validation(exc) from exc
        body = ImageSerializer(image, context=self.get_serializer_context()).data
        return Response(body, status=status.HTTP_201_CREATED if created else status.HTTP_200_OK)


STATUS_FILTER = [Label.Status.REQUEST, Label.Status.ACCEPTED, Label.Status.WITHDRAWN]


class LabelRequestViewSet(
    mixins.ListModelMixin,
    mixins.RetrieveModelMixin,
    mixins.DestroyModelMixin,
    RobotViewSet,
):
    """The client's label requests: ask, poll, withdraw."""

    serializer_class = LabelRequestSerializer
    parser_classes = [JSONParser, MultiPartParser, FormParser]

    def get_queryset(self):
        if self.client is None:
            return Label.objects.none()
        return selectors.label_requests_of_client(client=self.client)

    @extend_schema(
        parameters=[
            OpenApiParameter("status", OpenApiTypes.STR, enum=[str(s) for s in STATUS_FILTER]),
            OpenApiParameter("attribute_group", OpenApiTypes.STR, description="id or name"),
        ]
    )
    def list(self, request, *args, **kwargs):
        wanted = request.query_params.get("status") or None
        if wanted is not None and wanted not in STATUS_FILTER:
            raise exceptions.ValidationError(
                {"status": [f"Choose one of {', '.join(STATUS_FILTER)}."]}
            )
        group = None
        ref = request.query_params.get("attribute_group")
        if ref:
            group = selectors.attribute_group_resolve(client=self.client, ref=ref)
            if group is None:
                raise exceptions.ValidationError(
                    {"attribute_group": [unknown_group_message(self.client, ref)]}
                )
        qs = selectors.label_requests_of_client(client=self.client, status=wanted, group=group)
        page = self.paginate_queryset(qs)
        serializer = self.get_serializer(page, many=True)
        return self.get_paginated_response(serializer.data)

    @extend_schema(
        request={
            "application/json": LabelRequestCreateSerializer,
            "multipart/form-data": LabelRequestCreateSerializer,
        },
        responses={201: LabelRequestSerializer},
    )
    def create(self, request, *args, **kwargs):
        form = LabelRequestCreateSerializer(
            data=request.data, context=self.get_serializer_context()
        )
        form.is_valid(raise_exception=True)
        data = form.validated_data
        try:
            label = services.label_request_create(
                client=self.client,
                group=data["attribute_group"],
                bbox=data["bbox"],
                image=data.get("image_id"),
                upload=data.get("image"),
                hints=data.get("hints", []),
                min_matches=data.get("min_matches"),
                accept_confidence=data.get("accept_confidence"),
                callback_url=data.get("callback_url", ""),
                on_accept_job=data.get("on_accept_job"),
            )
        except DjangoValidationError as exc:
            raise _drf_validation(exc) from exc
        label = self.get_queryset().get(pk=label.pk)
        return Response(self.get_serializer(label).data, status=status.HTTP_201_CREATED)

    @extend_schema(
        responses={
            204: OpenApiResponse(description="Withdrawn (kept as withdrawn)."),
            409: OpenApiResponse(description="Already accepted."),
        }
    )
    def destroy(self, request, *args, **kwargs):
        label = self.get_object()
        services.label_withdraw(label=label)  # LabelConflict: 409 from the exception handler
        return Response(status=status.HTTP_204_NO_CONTENT)


class AttributeGroupViewSet(mixins.ListModelMixin, mixins.RetrieveModelMixin, RobotViewSet):
    """Platform attribute groups and the client's own."""

    serializer_class = AttributeGroupSerializer
    parser_classes = [JSONParser, MultiPartParser, FormParser]

    def get_queryset(self):
        return selectors.attribute_groups_visible(client=self.client)

    def get_permissions(self):
        # creating a group, or adding ground truth to one, needs a verified robot
        extra: list = []
        if self.action == "create":
            extra = [IsVerifiedRobotClient()]
        elif self.action == "labels" and self.request.method == "POST":
            extra = [IsVerifiedRobotClient(on_object=True)]
        return [*super().get_permissions(), *extra]

    @extend_schema(
        request=AttributeGroupCreateSerializer, responses={201: AttributeGroupSerializer}
    )
    def create(self, request, *args, **kwargs):
        client = self.client
        form = AttributeGroupCreateSerializer(data=request.data)
        form.is_valid(raise_exception=True)
        data = form.validated_data
        try:
            group = services.attribute_group_create(
                owner=client,
                name=data["name"],
                description=data.get("description", ""),
                attributes=[dict(a) for a in data["attributes"]],
                min_matches=data.get("min_matches"),
                accept_confidence=data.get("accept_confidence"),
                aggregation=data.get("aggregation"),
            )
        except DjangoValidationError as exc:
            raise _drf_validation(exc) from exc
        group = self.get_queryset().get(pk=group.pk)
        return Response(self.get_serializer(group).data, status=status.HTTP_201_CREATED)

    def _own_group(self) -> AttributeGroup:
        group = self.get_object()  # 404 unless visible
        if group.owner_id != getattr(self.client, "pk", None):
            raise exceptions.PermissionDenied("Only the group's owner may manage its ground truth.")
        return group

    @extend_schema(methods=["GET"], responses=GroundTruthSerializer(many=True))
    @extend_schema(
        methods=["POST"],
        request={
            "application/json": GroundTruthCreateSerializer,
            "multipart/form-data": GroundTruthCreateSerializer,
        },
        responses={201: GroundTruthSerializer},
    )
    @action(detail=True, methods=["get", "post"], url_path="labels")
    def labels(self, request, pk=None):
        group = self._own_group()
        if request.method == "GET":
            page = self.paginate_queryset(selectors.ground_truth_of_group(group=group))
            return self.get_paginated_response(GroundTruthSerializer(page, many=True).data)
        context = {**self.get_serializer_context(), "group": group}
        form = GroundTruthCreateSerializer(data=request.data, context=context)
        form.is_valid(raise_exception=True)
        data = form.validated_data
        try:
            label = services.ground_truth_create(
                group=group,
                attribute=data["attribute"],
                bbox=data["bbox"],
                image=data.get("image_id"),
                upload=data.get("image"),
                owner=self.client,
            )
        except DjangoValidationError as exc:
            raise _drf_validation(exc) from exc
        return Response(GroundTruthSerializer(label).data, status=status.HTTP_201_CREATED)
