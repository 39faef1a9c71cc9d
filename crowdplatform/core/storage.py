"""Static files in production: compressed, content-hashed names, ES-module imports rewritten.

Django's manifest storage rewrites ``import … from "./canvas.js"`` to the hashed name only
when asked (``support_js_module_import_aggregation``); without it a page loaded the hashed
``play.js``, which then imported the unhashed ``canvas.js`` -- uncacheable, or stale after
a deploy. With it, every file of the game can be served with a year-long cache lifetime.
"""

from __future__ import annotations

from whitenoise.storage import CompressedManifestStaticFilesStorage


class StaticFilesStorage(CompressedManifestStaticFilesStorage):
    support_js_module_import_aggregation = True
