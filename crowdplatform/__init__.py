"""crowdplatform: a crowdsourcing platform through which robots get help from people."""

from .celery import app as celery_app

__all__ = ("celery_app",)
