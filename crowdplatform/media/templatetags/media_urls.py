"""Stored media URLs made fetchable when a page is rendered (see
:mod:`crowdplatform.media.signing`).

``{{ item|media_src:"image_url" }}`` is ``item["image_url"]`` signed anew when platform
code put it there (``signing.item_url``: a reference with a valid ``ref``, or the image
named by ``image_id``); a URL a robot gave directly is left as it is, so a payload cannot
get a signature for someone else's file by naming its path.
"""

from __future__ import annotations

from django import template

from crowdplatform.media.signing import item_url, items_signed

register = template.Library()


@register.filter
def media_src(item, key: str) -> str:
    return item_url(item, key)


@register.filter
def media_items(items, key: str):
    """``{{ payload.crops|media_items:"image_url"|json_script:"..." }}``: the same, for a
    list of items handed to the page's script."""
    return items_signed(items, key)
