"""URL map. Every app may add pages (``<app>/urls.py``, mounted at the root, the app picks
its own prefixes) and API endpoints (``<app>/api_urls.py``, mounted under /api/v1/)."""

from importlib.util import find_spec

from django.conf import settings
from django.contrib import admin
from django.urls import include, path, re_path
from django.views.static import serve as serve_static
from drf_spectacular.views import SpectacularAPIView, SpectacularSwaggerView

from crowdplatform.accounts.forms import ThrottledAdminLoginForm
from crowdplatform.accounts.views import me
from crowdplatform.api import api_not_found
from crowdplatform.health import healthz
from crowdplatform.views import home

APPS_WITH_URLS = ("hits", "tilegame", "robots")

admin.site.site_header = "crowdplatform — requester workplace"
admin.site.site_title = "crowdplatform admin"
admin.site.index_title = "Campaigns, labels and robot clients"
admin.site.login_form = ThrottledAdminLoginForm

api_v1 = [path("me/", me, name="api-me")]
for app in APPS_WITH_URLS:
    if find_spec(f"{app}.api_urls") is not None:
        api_v1.append(path("", include(f"{app}.api_urls")))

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
for app in APPS_WITH_URLS:
    if find_spec(f"{app}.urls") is not None:
        urlpatterns.append(path("", include(f"{app}.urls")))

if settings.SERVE_MEDIA:
    media_prefix = settings.MEDIA_URL.strip("/")
    urlpatterns.append(
        re_path(
            rf"^{media_prefix}/(?P<path>.*)$", serve_static, {"document_root": settings.MEDIA_ROOT}
        )
    )
