"""crowdplatform: a crowdsourcing platform through which robots get help from people.

The Celery app lives in ``crowdplatform.celery`` (``celery -A crowdplatform`` finds it)
and is loaded when Django starts (``CoreConfig.ready``), not on package import, so the
PURE subpackages such as ``crowdplatform.quality`` stay free of Django and Celery.
"""
