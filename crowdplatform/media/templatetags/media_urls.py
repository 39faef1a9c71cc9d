"""Stored media URLs made fetchable when a page is rendered (see
:mod:`crowdplatform.media.signing`).

``{{ item|media_src:"image_url" }}`` is ``item["image_url"]`` signed anew when the item
names a stored image by ``image_id`` (whose ownership the HIT kinds checked when the
campaign was made); a URL a robot gave directly is left as it is, so a payload cannot
get a signature for someone else's file by naming its path.
"""

from __future__ import annotations

from django import template

from crowdplatform.media.signing import item_url

register = template.Library()


@register.filter
def media_src(item, key: str) -> str:
    return item_url(item, key)
