"""Test data for the label system: images as bytes, groups, labels, game sessions."""

from __future__ import annotations

import io
import itertools

from PIL import Image as PILImage

from crowdplatform.labels import services
from crowdplatform.labels.models import AttributeGroup, Label
from tilegame.models import GameSession

_colours = itertools.count(1)


def png_bytes(width: int = 64, height: int = 48, colour=None, fmt: str = "PNG") -> bytes:
    """A real image of the given size; each call draws a different colour (new SHA-256)."""
    if colour is None:
        n = next(_colours)
        colour = ((n * 37) % 256, (n * 91) % 256, (n * 53) % 256)
    img = PILImage.new("RGB", (width, height), colour)
    img.putpixel((0, 0), (255, 255, 255))
    out = io.BytesIO()
    img.save(out, format=fmt)
    return out.getvalue()


def upload_file(data: bytes | None = None, name: str = "photo.png", content_type="image/png"):
    from django.core.files.uploadedfile import SimpleUploadedFile

    return SimpleUploadedFile(name, png_bytes() if data is None else data, content_type)


def platform_group(
    name: str = "stiffness",
    attributes=(("soft", ""), ("medium", ""), ("hard", "")),
    **kwargs,
) -> AttributeGroup:
    existing = AttributeGroup.objects.filter(name=name, owner__isnull=True).first()
    if existing is not None:
        return existing
    return services.attribute_group_create(
        owner=None, name=name, attributes=list(attributes), **kwargs
    )


def stored_image(client=None, width: int = 64, height: int = 48):
    image, _ = services.image_store(upload=png_bytes(width, height), client=client)
    return image


def label_request(client, group: AttributeGroup | None = None, **kwargs) -> Label:
    group = group or platform_group()
    image = kwargs.pop("image", None) or stored_image(client)
    return services.label_request_create(
        client=client,
        group=group,
        bbox=kwargs.pop("bbox", [0, 0, 10, 10]),
        image=image,
        **kwargs,
    )


def ground_truth(group: AttributeGroup, attribute: str, owner=None) -> Label:
    return services.ground_truth_create(
        group=group,
        attribute=attribute,
        bbox=[0, 0, 16, 16],
        upload=png_bytes(32, 32),
        owner=owner,
    )


_seeds = itertools.count(1000)


#: The stored skill of a factory player: past probation (5 of 5 honeypots), reliability
#: 0.97 (alone, a posterior of 0.97 over three attributes: one match accepts a request
#: with min_matches 1 at the default 0.95).
TRUSTED = {"honeypots_seen": 5, "honeypots_correct": 5, "reliability": 0.97}


def player(username: str | None = None, *, trusted: bool = True, **skill):
    """A player without a usable password (hashing one costs ~0.3 s per user).

    ``trusted`` (default): with a stored skill past probation (:data:`TRUSTED`, updated
    with ``skill``), so their matches count; ``trusted=False``: a new account.
    """
    from django.contrib.auth import get_user_model

    from crowdplatform.accounts.models import WorkerSkill

    name = username or f"player{next(_seeds)}"
    user, _ = get_user_model().objects.get_or_create(username=name)
    if trusted:
        WorkerSkill.objects.update_or_create(user=user, defaults={**TRUSTED, **skill})
    return user


def game_session(group: AttributeGroup, player_=None) -> GameSession:
    player_ = player_ or player()
    return GameSession.objects.create(player=player_, attribute_group=group, seed=next(_seeds))


def record(label: Label, attribute_name: str, session: GameSession, key: str | None = None):
    attribute = label.group.attributes.get(name=attribute_name)
    return services.match_record(
        label=label,
        attribute=attribute,
        player=session.player,
        game_session=session,
        dedupe_key=key or f"k{next(_seeds)}",
    )
