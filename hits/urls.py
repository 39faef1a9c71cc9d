"""Worker pages under /hits/ (namespace "hits")."""

from django.urls import path

from . import views, views_external, views_supervise

app_name = "hits"

urlpatterns = [
    path("hits/", views.hit_list, name="list"),
    path("hits/mine/", views.my_work, name="my-work"),
    path("hits/qualifications/", views.qualification_list, name="qualifications"),
    path(
        "hits/qualifications/<int:type_id>/",
        views.qualification_test,
        name="qualification-test",
    ),
    path(
        "hits/campaigns/<int:campaign_id>/accept-next/",
        views.campaign_accept_next,
        name="accept-next",
    ),
    path("hits/external/<int:hit_id>/", views_external.external_question, name="external"),
    path("hits/assignments/<int:assignment_id>/", views.assignment_task, name="task"),
    path(
        "hits/assignments/<int:assignment_id>/submit/",
        views.assignment_submit_view,
        name="submit",
    ),
    path(
        "hits/assignments/<int:assignment_id>/reaccept/",
        views.assignment_reaccept_view,
        name="reaccept",
    ),
    path(
        "hits/assignments/<int:assignment_id>/return/",
        views.assignment_return_view,
        name="return",
    ),
    path("hits/supervise/", views_supervise.supervise_queue, name="supervise"),
    path("hits/supervise/<int:hit_id>/", views_supervise.supervise_item, name="supervise-item"),
    path("hits/<int:hit_id>/", views.hit_preview, name="preview"),
    path("hits/<int:hit_id>/accept/", views.hit_accept, name="accept"),
]
