"""Writes for attribute groups, label requests and ground truth.

Every function is keyword-only and raises :class:`django.core.exceptions.ValidationError`
with a dict naming the offending field (the API turns it into a 400), or
:class:`LabelConflict` (409) when the label's state forbids the change. Nothing is stored
when they raise (each runs in one transaction; an image file written for a failed request
stays in the content-addressed store and is reused by the next identical upload).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from decimal import Decimal, InvalidOperation

from django.core.exceptions import ValidationError
from django.db import IntegrityError, transaction
from django.utils import timezone

from crowdplatform.accounts.models import RobotClient
from crowdplatform.core.errors import Conflict, Forbidden, InvalidInput
from crowdplatform.core.jobspec import job_spec_check
from crowdplatform.labels.events import CallbackUrlRejected, callback_url_check
from crowdplatform.labels.models import Attribute, AttributeGroup, Label, name_validator
from crowdplatform.media.images import ImageRejected, VerifiedImage
from crowdplatform.media.models import Image, ImageUpload
from crowdplatform.media.services import image_store, image_verified

MAX_MIN_MATCHES = 10_000
MAX_ATTRIBUTES = 256


class GroupNotYours(Forbidden):
    """The client may not write to this group (unverified, or not its owner)."""


class LabelConflict(Conflict):
    """The label's status forbids the change (e.g. withdrawing an accepted label)."""


def _invalid(field: str, message: str) -> ValidationError:
    return ValidationError({field: [message]})


# --- thresholds and boxes ------------------------------------------------------------------


def threshold_min_matches(value: int | None, default: int, *, field: str = "min_matches") -> int:
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, int):
        raise _invalid(field, "Must be an integer.")
    if not 1 <= value <= MAX_MIN_MATCHES:
        raise _invalid(field, f"Must be between 1 and {MAX_MIN_MATCHES}.")
    return value


def threshold_accept_confidence(
    value: Decimal | float | str | None, default: Decimal, *, field: str = "accept_confidence"
) -> Decimal:
    if value is None:
        return default
    if isinstance(value, bool):
        raise _invalid(field, "Must be a number.")
    try:
        number = Decimal(repr(value)) if isinstance(value, float) else Decimal(str(value))
    except (InvalidOperation, ValueError) as exc:
        raise _invalid(field, "Must be a number.") from exc
    if not number.is_finite() or not Decimal(0) < number <= Decimal(1):
        raise _invalid(field, "Must be greater than 0 and at most 1.")
    if number != number.quantize(Decimal("0.0001")):
        raise _invalid(field, "At most 4 decimal places.")
    return number.quantize(Decimal("0.0001"))


def bbox_check(bbox: Sequence[int], width: int, height: int, *, field: str = "bbox") -> list[int]:
    """``[x, y, w, h]`` as ints: 4 integers, ``w, h > 0``, the box inside the image."""
    if isinstance(bbox, str | bytes) or len(bbox) != 4:
        raise _invalid(field, "Give the box as [x, y, w, h].")
    if any(isinstance(v, bool) or not isinstance(v, int) for v in bbox):
        raise _invalid(field, "x, y, w and h must be integers.")
    x, y, w, h = (int(v) for v in bbox)
    if x < 0 or y < 0:
        raise _invalid(field, "x and y must be >= 0.")
    if w <= 0 or h <= 0:
        raise _invalid(field, "w and h must be > 0.")
    if x + w > width or y + h > height:
        raise _invalid(
            field, f"The box [{x}, {y}, {w}, {h}] is not inside the {width}×{height} image."
        )
    return [x, y, w, h]


# --- attribute groups --------------------------------------------------------------------


def _attribute_specs(attributes: Iterable) -> list[tuple[str, str]]:
    specs: list[tuple[str, str]] = []
    for item in attributes:
        if isinstance(item, str):
            name, supercategory = item, ""
        elif isinstance(item, dict):
            name, supercategory = item.get("name", ""), item.get("supercategory", "") or ""
        else:
            name, supercategory = item
        specs.append((str(name).strip(), str(supercategory).strip()))
    names = [name for name, _ in specs]
    if len(specs) < 2:
        raise _invalid("attributes", "A group needs at least two attributes.")
    if len(specs) > MAX_ATTRIBUTES:
        raise _invalid("attributes", f"At most {MAX_ATTRIBUTES} attributes.")
    if len(set(names)) != len(names):
        raise _invalid("attributes", "Attribute names must be unique within the group.")
    for name, supercategory in specs:
        try:
            name_validator(name)
        except ValidationError as exc:
            raise _invalid("attributes", f"{name!r}: {exc.messages[0]}") from exc
        if len(name) > 64 or len(supercategory) > 64:
            raise _invalid("attributes", "Names and super-categories have at most 64 characters.")
    return specs


@transaction.atomic
def attribute_group_create(
    *,
    owner: RobotClient | None,
    name: str,
    attributes: Iterable,
    description: str = "",
    min_matches: int | None = None,
    accept_confidence: Decimal | float | str | None = None,
    aggregation: str | None = None,
) -> AttributeGroup:
    """A new group with its attributes (``(name, supercategory)`` pairs, dicts or names).

    ``aggregation``: ``weighted`` (default: skill-weighted posterior over distinct
    players) or ``share`` (seed 001's plain share of matches).

    ``owner`` is None for a platform group, else a *verified* robot client. A client
    group may not take the name of a platform group (names then stay unambiguous).
    """
    if owner is not None and not owner.verified:
        raise GroupNotYours("Only verified robot clients may create attribute groups.")
    name = (name or "").strip()
    try:
        name_validator(name)
    except ValidationError as exc:
        raise _invalid("name", exc.messages[0]) from exc
    if len(name) > 64:
        raise _invalid("name", "At most 64 characters.")
    clash = AttributeGroup.objects.filter(name=name, owner__isnull=True)
    if owner is not None:
        clash = clash | AttributeGroup.objects.filter(name=name, owner=owner)
    if clash.exists():
        raise _invalid("name", f"An attribute group named {name!r} exists already.")
    specs = _attribute_specs(attributes)
    aggregation = aggregation or AttributeGroup.Aggregation.WEIGHTED
    if aggregation not in AttributeGroup.Aggregation.values:
        raise _invalid("aggregation", "Use 'weighted' or 'share'.")
    group = AttributeGroup(
        aggregation=aggregation,
        owner=owner,
        name=name,
        description=description or "",
        min_matches=threshold_min_matches(min_matches, AttributeGroup().min_matches),
        accept_confidence=threshold_accept_confidence(
            accept_confidence, AttributeGroup().accept_confidence
        ),
    )
    try:
        with transaction.atomic():
            group.save()
    except IntegrityError as exc:  # a concurrent create with the same name
        raise _invalid("name", f"An attribute group named {name!r} exists already.") from exc
    Attribute.objects.bulk_create(
        [Attribute(group=group, name=n, supercategory=s) for n, s in specs]
    )
    return group


def attribute_resolve(*, group: AttributeGroup, ref: Attribute | str | int, field: str):
    """An attribute of ``group`` by object, name or id; else a ValidationError on ``field``."""
    if isinstance(ref, Attribute):
        if ref.group_id != group.pk:
            raise _invalid(field, f"{ref.name!r} is not an attribute of {group.name!r}.")
        return ref
    text = str(ref).strip()
    qs = group.attributes.all()
    found = qs.filter(name=text).first()
    if found is None and text.isascii() and text.isdigit():
        found = qs.filter(pk=int(text)).first()
    if found is None:
        raise _invalid(field, f"{text!r} is not an attribute of {group.name!r}.")
    return found


# --- images ------------------------------------------------------------------------------


def _verified(upload, field: str) -> VerifiedImage:
    try:
        return image_verified(upload, field=field)
    except ImageRejected as exc:
        raise _invalid(field, str(exc)) from exc


def _image_for(*, client: RobotClient | None, image: Image | None, upload) -> Image:
    if (image is None) == (upload is None):
        message = "Give exactly one of image (a file) and image_id."
        raise ValidationError({"image": [message], "image_id": [message]})
    if upload is not None:
        stored, _ = image_store(upload=upload, client=client, field="image")
        return stored
    assert image is not None
    if client is not None and not ImageUpload.objects.filter(image=image, client=client).exists():
        raise _invalid("image_id", "Unknown image.")
    return image


def _image_and_box(
    *, client: RobotClient | None, image: Image | None, upload, bbox: Sequence[int]
) -> tuple[Image, list[int]]:
    """The label's image and its checked box; a new upload is stored only if the box fits."""
    if upload is not None and image is None:
        verified = _verified(upload, "image")
        box = bbox_check(bbox, verified.width, verified.height)
        return _image_for(client=client, image=None, upload=verified), box
    stored = _image_for(client=client, image=image, upload=upload)
    return stored, bbox_check(bbox, stored.width, stored.height)


# --- labels ------------------------------------------------------------------------------


def _visible_to(group: AttributeGroup, client: RobotClient) -> bool:
    return group.owner_id is None or group.owner_id == client.pk


@transaction.atomic
def label_request_create(
    *,
    client: RobotClient,
    group: AttributeGroup,
    bbox: Sequence[int],
    image: Image | None = None,
    upload=None,
    hints: Iterable[Attribute | str] = (),
    min_matches: int | None = None,
    accept_confidence: Decimal | float | str | None = None,
    callback_url: str = "",
    on_accept_job: dict | None = None,
) -> Label:
    """A robot client asks the crowd which attribute of ``group`` the box shows.

    Either ``image`` (one the client uploaded) or ``upload`` (new bytes). ``hints`` are
    permissible attributes: matches to other attributes are not counted, and games
    only show the request next to at least one of them. Thresholds default to the
    group's. ``on_accept_job`` (``{"kind", "payload"}``, see
    :mod:`crowdplatform.core.jobspec`) is a robot job created for ``client`` when the
    label is accepted.
    """
    if not _visible_to(group, client):
        raise _invalid("attribute_group", "Unknown attribute group.")
    min_m = threshold_min_matches(min_matches, group.min_matches)
    accept = threshold_accept_confidence(accept_confidence, group.accept_confidence)
    hint_attributes = {attribute_resolve(group=group, ref=h, field="hints") for h in hints}
    callback_url = (callback_url or "").strip()
    if callback_url:
        try:
            callback_url_check(callback_url)
        except CallbackUrlRejected as exc:
            raise _invalid("callback_url", str(exc)) from exc
    try:
        job_spec = job_spec_check(on_accept_job, field="on_accept_job")
    except InvalidInput as exc:
        raise _invalid("on_accept_job", exc.detail) from exc
    stored, box = _image_and_box(client=client, image=image, upload=upload, bbox=bbox)
    label = Label.objects.create(
        image=stored,
        group=group,
        status=Label.Status.REQUEST,
        bbox_x=box[0],
        bbox_y=box[1],
        bbox_w=box[2],
        bbox_h=box[3],
        min_matches=min_m,
        accept_confidence=accept,
        owner=client,
        callback_url=callback_url,
        on_accept_job=job_spec,
    )
    if hint_attributes:
        label.hints.set(hint_attributes)
    return label


@transaction.atomic
def ground_truth_create(
    *,
    group: AttributeGroup,
    attribute: Attribute | str,
    bbox: Sequence[int],
    image: Image | None = None,
    upload=None,
    owner: RobotClient | None = None,
) -> Label:
    """A known label seeding ``group`` (platform ground truth, or a verified owner's)."""
    if owner is None:
        if group.owner_id is not None:
            raise GroupNotYours("Platform ground truth goes into platform groups.")
    elif group.owner_id != owner.pk or not owner.verified:
        raise GroupNotYours("Only the group's verified owner may add ground truth.")
    resolved = attribute_resolve(group=group, ref=attribute, field="attribute")
    stored, box = _image_and_box(client=owner, image=image, upload=upload, bbox=bbox)
    return Label.objects.create(
        image=stored,
        group=group,
        attribute=resolved,
        status=Label.Status.GROUND_TRUTH,
        bbox_x=box[0],
        bbox_y=box[1],
        bbox_w=box[2],
        bbox_h=box[3],
        confidence=1.0,
        min_matches=group.min_matches,
        accept_confidence=group.accept_confidence,
        owner=owner,
    )


@transaction.atomic
def label_withdraw(*, label: Label) -> Label:
    """Withdraw a request: kept as ``withdrawn``, never served to a game again.

    Withdrawing twice is a no-op. Raises :class:`LabelConflict` for an accepted label
    (its result stands) or ground truth.
    """
    locked = Label.objects.select_for_update().get(pk=label.pk)
    if locked.status == Label.Status.WITHDRAWN:
        return locked
    if locked.status != Label.Status.REQUEST:
        raise LabelConflict(f"A label with status {locked.status!r} cannot be withdrawn.")
    locked.status = Label.Status.WITHDRAWN
    locked.withdrawn_at = timezone.now()
    locked.save(update_fields=["status", "withdrawn_at", "updated_at"])
    return locked


@transaction.atomic
def label_confirm(*, label: Label) -> Label:
    """Confirm an accepted crowd label: from now on games may show it as a known tile or
    use it as a honeypot (:func:`crowdplatform.labels.selectors.labels_usable_as_known`).

    Confirming twice is a no-op. Raises :class:`LabelConflict` unless the label is
    accepted (ground truth needs no confirmation; an open request has no result yet).
    """
    locked = Label.objects.select_for_update().get(pk=label.pk)
    if locked.status != Label.Status.ACCEPTED:
        raise LabelConflict(f"A label with status {locked.status!r} cannot be confirmed.")
    if locked.confirmed_at is None:
        locked.confirmed_at = timezone.now()
        locked.save(update_fields=["confirmed_at", "updated_at"])
    return locked
