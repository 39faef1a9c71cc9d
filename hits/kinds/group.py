"""The ``group`` HIT kind: sort up to 20 masked object crops into bins, one bin per object.

Seed 002 §III-C: "We present 20 masked object images to a worker and ask them to place
the objects in bins. [...] Images placed into the same bin are considered the same object.
When two images are placed into different bins, they are considered different objects."
The links of all answers form a sparse signed graph that is clustered; clusters with
fewer than 5 members are discarded.

Config ``{"min_size": 5, "gold_min_ari": 0.8}``: the smallest cluster kept by the
aggregation, and the adjusted Rand index an answer needs to pass a gold HIT.
Payload ``{"crops": [{"id": str, "image_id": int} | {"id": str, "image_url": str}, ...]}``:
2 to :data:`MAX_CROPS` crops with distinct ids. A crop from the images app gives its
``image_id`` and its ``image_url`` becomes the stored image's URL (a given one is replaced);
otherwise ``image_url`` must be a path on this site (``/media/...``): a HIT never sends
workers' browsers elsewhere. As for outlines, :meth:`GroupKind.validate_payload` checks
that the images exist and :meth:`GroupKind.validate_payload_for_owner` (called by the
campaign services) that the campaign's owner may show them.
Answer ``{"bins": [[crop id, ...], ...]}``: a partition of the crops -- every crop in
exactly one bin, no unknown ids; empty bins are dropped.

Aggregation (:func:`group_consensus`) is :class:`crowdplatform.quality.partition.
PartitionConsensus` (correlation clustering, see its module notes for why): the kept
clusters, the dropped crops, every answer's ARI with the clustering (the workers' quality
signal) and answers flagged as trivial work. Trivial work (seed 002 §II-C) is every crop
in one bin while the reference shows several objects (or every crop alone while it puts
some together): the gold answer on gold HITs, the consensus otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from django.utils.html import escape, format_html, format_html_join

from crowdplatform.media.models import Image, ImageUpload
from crowdplatform.media.signing import item_url, media_reference
from crowdplatform.quality.partition import PartitionConsensus, partition_ari, trivial_partition
from hits.kinds import KindValidationError, register
from hits.kinds.build import reject_unknown

MAX_CROPS = 20
MIN_CROPS = 2
MAX_ID = 100
MAX_URL = 500
DEFAULT_CONFIG: dict[str, Any] = {"min_size": 5, "gold_min_ari": 0.8}


# --------------------------------------------------------------------------- pure helpers


def clean_id(value: Any, *, field: str) -> str:
    """A non-empty item id of at most :data:`MAX_ID` characters."""
    if not isinstance(value, str) or not value.strip() or len(value) > MAX_ID:
        raise KindValidationError(
            {field: f"must be a non-empty string of at most {MAX_ID} characters"}
        )
    return value


def clean_url(value: Any, *, field: str) -> str:
    """A path on this site (``/media/...``), nothing a page could run or fetch elsewhere.

    Refused: absolute addresses (``https://...``: use an ``image_id`` from the images app),
    other schemes (``javascript:``, ``data:``), protocol-relative ``//host``, whitespace,
    quotes and angle brackets.
    """
    if not isinstance(value, str) or not value:
        raise KindValidationError({field: "must be a /path on this site"})
    if len(value) > MAX_URL:
        raise KindValidationError({field: f"at most {MAX_URL} characters"})
    if any(c.isspace() or c in "\"'<>\\`" for c in value):
        raise KindValidationError({field: "must not contain spaces, quotes or angle brackets"})
    if value.startswith("/") and not value.startswith("//"):
        return value
    raise KindValidationError(
        {field: "must be a /path on this site (give image_id for an image of the images app)"}
    )


def clean_image_id(value: Any, *, field: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise KindValidationError({field: "must be the id of an uploaded image"})
    return value


def images_resolve(
    refs: Sequence[tuple[str, int]],
    *,
    owner_client: Any = None,
    owner_user: Any = None,
    check_owner: bool = False,
) -> dict[int, str]:
    """URLs of the images ``refs`` (``(field, image_id)`` pairs) name, in one query each.

    With ``check_owner`` an image must also be the owner's: a robot client's own uploads; a
    requester's, the uploads of any of their robot clients; a superuser's, any. An image
    that does not exist or is not the owner's is refused alike, naming the first field.
    """
    ids = {image_id for _, image_id in refs}
    urls = dict(Image.objects.filter(pk__in=ids).values_list("pk", "file"))
    if check_owner:
        uploads = ImageUpload.objects.filter(image_id__in=ids)
        if owner_client is not None:
            allowed = set(uploads.filter(client=owner_client).values_list("image_id", flat=True))
        elif owner_user is not None and getattr(owner_user, "is_superuser", False):
            allowed = ids
        elif owner_user is not None:
            allowed = set(
                uploads.filter(client__owner=owner_user).values_list("image_id", flat=True)
            )
        else:
            allowed = set()
        urls = {pk: name for pk, name in urls.items() if pk in allowed}
    for field, image_id in refs:
        if image_id not in urls:
            raise KindValidationError({field: f"no image with id {image_id}"})
    # unsigned references: pages sign them when rendered (crowdplatform.media.signing)
    return {pk: media_reference(name) for pk, name in urls.items()}


def _number(
    config: Mapping[str, Any], key: str, *, low: float, high: float, integer: bool
) -> float | int:
    value = config[key]
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if ok and integer:
        ok = float(value).is_integer()
    if not ok or not low <= value <= high:
        what = "an integer" if integer else "a number"
        raise KindValidationError({key: f"must be {what} from {low:g} to {high:g}"})
    return int(value) if integer else float(value)


def clean_config(config: Any) -> dict[str, Any]:
    """The campaign inputs, defaults filled in (see :data:`DEFAULT_CONFIG`)."""
    if config is None:
        config = {}
    if not isinstance(config, dict):
        raise KindValidationError({"config": "must be an object"})
    reject_unknown(config, tuple(DEFAULT_CONFIG))
    out = {**DEFAULT_CONFIG, **config}
    return {
        "min_size": _number(out, "min_size", low=1, high=1000, integer=True),
        "gold_min_ari": _number(out, "gold_min_ari", low=-1, high=1, integer=False),
    }


def clean_payload(payload: Any) -> dict[str, Any]:
    """The payload's shape, without the database (crops with ``image_id`` keep no URL yet:
    :func:`payload_with_images` fills it in)."""
    if not isinstance(payload, dict):
        raise KindValidationError({"payload": "must be an object with crops"})
    reject_unknown(payload, ("crops",))
    crops = payload.get("crops")
    if not isinstance(crops, list) or not MIN_CROPS <= len(crops) <= MAX_CROPS:
        raise KindValidationError({"crops": f"must be a list of {MIN_CROPS} to {MAX_CROPS} crops"})
    seen: set[str] = set()
    out = []
    for i, crop in enumerate(crops):
        field = f"crops[{i}]"
        if not isinstance(crop, dict) or "id" not in crop:
            raise KindValidationError({field: 'must be {"id": str, "image_id": int}'})
        reject_unknown(crop, ("id", "image_id", "image_url"))
        crop_id = clean_id(crop["id"], field=f"{field}.id")
        if crop_id in seen:
            raise KindValidationError({f"{field}.id": f"duplicate crop id {crop_id!r}"})
        seen.add(crop_id)
        if crop.get("image_id") is not None:
            image_id = clean_image_id(crop["image_id"], field=f"{field}.image_id")
            out.append({"id": crop_id, "image_id": image_id})
        elif "image_url" in crop:
            out.append(
                {
                    "id": crop_id,
                    "image_url": clean_url(crop["image_url"], field=f"{field}.image_url"),
                }
            )
        else:
            raise KindValidationError({f"{field}.image_id": "give the crop's image_id"})
    return {"crops": out}


def payload_with_images(
    payload: dict[str, Any],
    *,
    owner_client: Any = None,
    owner_user: Any = None,
    check_owner: bool = False,
) -> dict[str, Any]:
    """A shape-checked payload with the stored URL of every crop given by ``image_id``."""
    refs = [
        (f"crops[{i}].image_id", c["image_id"])
        for i, c in enumerate(payload["crops"])
        if "image_id" in c
    ]
    if not refs:
        return payload
    urls = images_resolve(
        refs, owner_client=owner_client, owner_user=owner_user, check_owner=check_owner
    )
    return {
        "crops": [
            {**c, "image_url": urls[c["image_id"]]} if "image_id" in c else c
            for c in payload["crops"]
        ]
    }


def crop_ids(payload: Mapping[str, Any]) -> list[str]:
    return [c["id"] for c in payload.get("crops", [])]


def clean_answer(answer: Any, payload: Mapping[str, Any]) -> dict[str, Any]:
    """A partition of the payload's crops: each in exactly one bin; empty bins dropped."""
    if not isinstance(answer, dict):
        raise KindValidationError({"answer": "must be an object with bins"})
    reject_unknown(answer, ("bins",))
    bins = answer.get("bins")
    if not isinstance(bins, list):
        raise KindValidationError({"bins": "must be a list of bins, each a list of crop ids"})
    known = crop_ids(payload)
    known_set = set(known)
    where: dict[str, int] = {}
    out: list[list[str]] = []
    for b, members in enumerate(bins):
        if not isinstance(members, list):
            raise KindValidationError({f"bins[{b}]": "must be a list of crop ids"})
        for j, crop_id in enumerate(members):
            field = f"bins[{b}][{j}]"
            if not isinstance(crop_id, str) or crop_id not in known_set:
                raise KindValidationError({field: f"{crop_id!r} is not a crop of this HIT"})
            if crop_id in where:
                raise KindValidationError(
                    {field: f"crop {crop_id!r} is already in bin {where[crop_id] + 1}"}
                )
            where[crop_id] = b
        if members:
            out.append(list(members))
    missing = [c for c in known if c not in where]
    if missing:
        shown = ", ".join(missing[:5]) + (" …" if len(missing) > 5 else "")
        raise KindValidationError(
            {"bins": f"put every crop in a bin ({len(missing)} left: {shown})"}
        )
    return {"bins": out}


def trivial_reason(answer: Mapping[str, Any], reference: Mapping[str, Any]) -> str | None:
    """Why ``answer`` is trivial work by ``reference`` (a gold or consensus answer), or None."""
    return trivial_partition(answer.get("bins") or [], reference.get("bins") or [])


def group_consensus(
    answers: Sequence[Mapping[str, Any]],
    *,
    min_size: int = DEFAULT_CONFIG["min_size"],
    sample_weight: Sequence[float] | None = None,
    random_state: int = 0,
) -> dict[str, Any]:
    """Cluster the crops of several cleaned answers (of one HIT, or of many HITs whose crop
    ids are global, e.g. ``mask:<id>``).

    Returns
    -------
    dict
        ``clusters`` (lists of crop ids, largest first, each >= ``min_size``),
        ``partition`` (every cluster before the small ones are dropped, largest first),
        ``dropped`` (crops of smaller clusters), ``answer_ari`` (one ARI per answer, its
        agreement with the clustering before dropping), ``disagreement`` (the clustering's
        cost) and ``trivial`` (``[{"answer": index, "reason": str}]``, judged against
        the clustering).
    """
    partitions = [list(a.get("bins") or []) for a in answers]
    if not any(partitions):
        return {
            "clusters": [],
            "partition": [],
            "dropped": [],
            "answer_ari": [],
            "disagreement": 0.0,
            "trivial": [],
        }
    model = PartitionConsensus(min_size=min_size, random_state=random_state).fit(
        partitions, sample_weight=sample_weight
    )
    raw: dict[int, list[Any]] = {}
    for item, label in zip(model.items_, model.raw_labels_.tolist(), strict=True):
        raw.setdefault(label, []).append(item)
    reference = {"bins": list(raw.values())}
    trivial = []
    for i, answer in enumerate(answers):
        reason = trivial_reason(answer, reference)
        if reason:
            trivial.append({"answer": i, "reason": reason})
    return {
        "clusters": [list(c) for c in model.clusters_],
        "partition": reference["bins"],
        "dropped": [
            item
            for item, label in zip(model.items_, model.labels_.tolist(), strict=True)
            if label < 0
        ],
        "answer_ari": [float(x) for x in model.partition_ari_],
        "disagreement": float(model.disagreement_),
        "trivial": trivial,
    }


# --------------------------------------------------------------------------- rendering


def render_bins(
    answer: Mapping[str, Any], payload: Mapping[str, Any], *, thumb_px: int = 56
) -> str:
    """Bins as rows of crop thumbnails (inline styles: readable in the admin unstyled)."""
    urls = {c["id"]: item_url(c, "image_url") for c in payload.get("crops", [])}
    rows = []
    for n, members in enumerate(answer.get("bins") or [], start=1):
        thumbs = format_html_join(
            "",
            '<img src="{}" alt="crop {}" title="{}" width="{}" height="{}" loading="lazy" '
            'style="object-fit:contain;background:#eef0f4;border:1px solid #d5d9e3;'
            'border-radius:4px;margin:2px">',
            ((urls.get(c, ""), c, c, thumb_px, thumb_px) for c in members),
        )
        rows.append(
            format_html(
                '<div class="group-answer-bin" style="display:flex;flex-wrap:wrap;'
                'align-items:center;gap:2px;margin:3px 0">'
                '<strong style="min-width:4.5em">Bin {} ({})</strong>{}</div>',
                n,
                len(members),
                thumbs,
            )
        )
    return format_html(
        '<div class="hit-answer hit-answer-group" style="min-width:30em">{}</div>',
        format_html_join("", "{}", ((r,) for r in rows)),
    )


# --------------------------------------------------------------------------- the kind


class GroupKind:
    name = "group"
    #: The settings the admin renders as form fields (type and default from the config).
    config_schema: dict[str, dict[str, Any]] = {
        "min_size": {
            "help": "Clusters with fewer crops are dropped from the consensus.",
            "min": 1,
            "max": 1000,
        },
        "gold_min_ari": {
            "help": "Adjusted Rand index an answer needs with the gold partition.",
            "min": -1,
            "max": 1,
        },
    }
    label = "Group object crops into bins (one bin per object)"
    template = "hits/kinds/group.html"

    def validate_config(self, config: dict[str, Any]) -> dict[str, Any]:
        return clean_config(config)

    def validate_payload(self, payload: Any, config: dict[str, Any]) -> dict[str, Any]:
        """Shape, then the images named by ``image_id`` must exist (their URLs filled in).
        The campaign's owner is not known here: see :meth:`validate_payload_for_owner`."""
        return payload_with_images(clean_payload(payload))

    def validate_payload_for_owner(
        self,
        payload: Any,
        config: dict[str, Any],
        *,
        owner_client: Any = None,
        owner_user: Any = None,
    ) -> dict[str, Any]:
        """:meth:`validate_payload`, and every image must be the owner's (see
        :func:`images_resolve`); another owner's image is refused as if it did not exist."""
        return payload_with_images(
            clean_payload(payload),
            owner_client=owner_client,
            owner_user=owner_user,
            check_owner=True,
        )

    def validate_answer(
        self, answer: Any, payload: dict[str, Any], config: dict[str, Any]
    ) -> dict[str, Any]:
        return clean_answer(answer, payload)

    def render_answer(self, answer: dict[str, Any], payload: dict[str, Any]) -> str:
        if not isinstance(answer, dict):
            return escape("(no answer)")
        return render_bins(answer, payload)

    def aggregate(
        self,
        payload: dict[str, Any],
        answers: list[dict[str, Any]],
        config: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        cfg = clean_config(config or {})
        return group_consensus(answers, min_size=cfg["min_size"])

    def gold_match(
        self,
        answer: dict[str, Any],
        gold_answer: dict[str, Any],
        config: dict[str, Any] | None = None,
    ) -> bool:
        """Passed when the answer's ARI with the gold partition reaches ``gold_min_ari``
        and the answer is not trivial work by the gold."""
        cfg = clean_config(config or {})
        if trivial_reason(answer, gold_answer):
            return False
        score = partition_ari(answer.get("bins") or [], gold_answer.get("bins") or [])
        return score >= cfg["gold_min_ari"]

    def trivial_reason(
        self, answer: dict[str, Any], payload: dict[str, Any], gold_answer: dict[str, Any] | None
    ) -> str | None:
        """Why the answer is trivial work (needs the gold: one object per tray is legal)."""
        if gold_answer is None:
            return None
        return trivial_reason(answer, gold_answer)


KIND = register(GroupKind())
