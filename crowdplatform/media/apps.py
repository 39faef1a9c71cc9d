from django.apps import AppConfig


class MediaConfig(AppConfig):
    """Images: verification, content-addressed storage, crops (used by labels and HITs)."""

    name = "crowdplatform.media"
    label = "media"
    verbose_name = "Images"
