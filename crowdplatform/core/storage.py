"""Storages. Static files in production: compressed, content-hashed names, ES-module imports rewritten.

Django's manifest storage rewrites ``import … from "./canvas.js"`` to the hashed name only
when asked (``support_js_module_import_aggregation``); without it a page loaded the hashed
``play.js``, which then imported the unhashed ``canvas.js`` -- uncacheable, or stale after
a deploy. With it, every file of the game can be served with a year-long cache lifetime.

Uploaded media with ``MEDIA_STORAGE=s3``: :class:`MediaS3Storage`.
"""

from __future__ import annotations

from django.conf import settings
from storages.backends.s3 import S3Storage
from storages.utils import clean_name
from whitenoise.storage import CompressedManifestStaticFilesStorage


class StaticFilesStorage(CompressedManifestStaticFilesStorage):
    support_js_module_import_aggregation = True


class MediaS3Storage(S3Storage):
    """Uploads on an S3-compatible service (AWS S3, MinIO), read through presigned URLs.

    Objects are private (no ACL, ``querystring_auth``): a URL works only with its
    signature and until ``MEDIA_URL_EXPIRY_SECONDS`` have passed. The app reaches the
    service at ``AWS_S3_ENDPOINT_URL`` (in docker-compose: ``http://minio:9000``, a name
    only the containers resolve); browsers and robots at ``MEDIA_S3_PUBLIC_ENDPOINT_URL``
    (a host of its own, never the application's origin). A presigned URL signs its host,
    so URLs are signed for the public endpoint -- locally, by botocore, with no request.
    The responses say ``inline`` with the file's name and its image content type.
    """

    def __init__(self, **settings_overrides):
        options = {
            "bucket_name": settings.AWS_STORAGE_BUCKET_NAME,
            "endpoint_url": settings.AWS_S3_ENDPOINT_URL or None,
            "region_name": settings.AWS_S3_REGION_NAME or None,
            "access_key": settings.AWS_ACCESS_KEY_ID or None,
            "secret_key": settings.AWS_SECRET_ACCESS_KEY or None,
            "querystring_auth": True,
            "querystring_expire": settings.MEDIA_URL_EXPIRY_SECONDS,
            "default_acl": None,
            "file_overwrite": True,  # content-addressed names: the same name, the same bytes
            "signature_version": "s3v4",
            "addressing_style": "path",
        }
        options.update(settings_overrides)
        super().__init__(**options)
        self._public_client = None

    def _presigning_client(self):
        public = settings.MEDIA_S3_PUBLIC_ENDPOINT_URL
        if not public:
            return self.bucket.meta.client
        if self._public_client is None:
            from botocore.config import Config

            self._public_client = self._create_session().client(
                "s3",
                endpoint_url=public,
                region_name=self.region_name or "us-east-1",
                config=Config(signature_version="s3v4", s3={"addressing_style": "path"}),
            )
        return self._public_client

    def url(self, name, parameters=None, expire=None, http_method=None):
        key = self._normalize_name(clean_name(name))
        params = {"Bucket": self.bucket_name, "Key": key, **(parameters or {})}
        filename = key.rsplit("/", 1)[-1]
        params.setdefault("ResponseContentDisposition", f'inline; filename="{filename}"')
        return self._presigning_client().generate_presigned_url(
            "get_object",
            Params=params,
            ExpiresIn=self.querystring_expire if expire is None else expire,
            HttpMethod=http_method,
        )
