"""WSGI entry point (gunicorn crowdplatform.wsgi)."""

import os

from django.core.wsgi import get_wsgi_application

os.environ.setdefault("DJANGO_SETTINGS_MODULE", "crowdplatform.settings")
application = get_wsgi_application()
