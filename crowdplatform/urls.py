"""URL map. Every app may add pages (``<app>/urls.py``, mounted at the root, the app picks
its own prefixes) and API endpoints (``<app>/api_urls.py``, mounted under /api/v1/)."""

from importlib.util import find_spec

from django.apps import apps
from django.contrib import admin
from django.urls import include, path, re_path
from drf_spectacular.views import SpectacularAPIView, SpectacularSwaggerView

from crowdplatform.accounts.forms import ThrottledAdminLoginForm
from crowdplatform.accounts.views import me
from crowdplatform.core.api import api_not_found
from crowdplatform.health import healthz
from crowdplatform.views import home

admin.site.site_header = "crowdplatform — requester workplace"
admin.site.site_title = "crowdplatform admin"
admin.site.index_title = "Campaigns, labels and robot clients"
admin.site.login_form = ThrottledAdminLoginForm

api_v1 = [path("me/", me, name="api-me")]
for config in apps.get_app_configs():
    if (
        config.name.startswith(("django.", "rest_framework", "drf_"))
        or config.name == "crowdplatform"
    ):
        continue
    if find_spec(f"{config.name}.api_urls") is not None:
        api_v1.append(path("", include(f"{config.name}.api_urls")))

urlpatterns = [
    path("", home, name="home"),
    path("healthz", healthz, name="healthz"),
    path("admin/", admin.site.urls),
    path("accounts/", include("crowdplatform.accounts.urls")),
    path("api/v1/", include(api_v1)),
    path("api/schema/", SpectacularAPIView.as_view(), name="api-schema"),
    path("api/docs/", SpectacularSwaggerView.as_view(url_name="api-schema"), name="api-docs"),
    re_path(r"^api/", api_not_found),
]
for config in apps.get_app_configs():
    if config.name.startswith(("django.", "rest_framework", "drf_")) or config.name in (
        "crowdplatform",
        "crowdplatform.accounts",
    ):
        continue
    if find_spec(f"{config.name}.urls") is not None:
        urlpatterns.append(path("", include(f"{config.name}.urls")))
# Uploaded media (MEDIA_STORAGE=local): crowdplatform/media/urls.py, signed URLs only.
