from crowdplatform.accounts.selectors import user_is_requester


def roles(request):
    user = getattr(request, "user", None)
    return {"is_requester": user_is_requester(user) if user is not None else False}


def navigation(request):
    """Navigation links contributed by apps: an AppConfig may define
    ``nav_links = [("Label", "url-name"), ...]``, optionally with a third element, a
    one-line description shown on the home page; links whose name does not resolve are
    left out, so an app without pages adds nothing."""
    from django.apps import apps
    from django.urls import NoReverseMatch, reverse

    links = []
    for config in apps.get_app_configs():
        for label, name, *description in getattr(config, "nav_links", ()):
            try:
                links.append(
                    {
                        "label": label,
                        "url": reverse(name),
                        "description": description[0] if description else "",
                    }
                )
            except NoReverseMatch:
                continue
    return {"nav_links": links}
