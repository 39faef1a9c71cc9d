"""Who owns and who may see each object: written once, used by selectors, the API, the admin.

Every model that an admin page or an API shows has a rule in :data:`RULES`:

* a tuple of **owner paths**: lookups from the model to the owner. ``client:<path>``
  leads to a :class:`~crowdplatform.accounts.models.RobotClient` (the robot owns it, and
  so does the robot's owner, a requester); ``user:<path>`` leads straight to the user
  who owns it (e.g. a campaign a requester made in the admin). An object is visible to a
  requester when any path reaches them, and to a robot when any client path reaches it.
* :data:`PLATFORM`: platform data (players' game records, workers' accounts) -- platform
  admins (superusers) only.
* ``public:<path>`` (with owner paths): rows whose owner at ``<path>`` is empty are the
  platform's (e.g. the platform's attribute groups) -- every staff user may look at them,
  only platform admins may change them.
* :data:`SHARED`: platform-wide read-only aggregates (the live ``c_m``, goal models
  trained on everyone's data) -- every staff user may look.

A superuser sees everything. :class:`TenantAdminMixin` applies the rule to an admin's
list, its change pages (another requester's object is a 404, as if it did not exist)
and the choices of its foreign keys; a test walks every registered admin and checks that
a requester sees only their own robots' objects.
"""

from __future__ import annotations

from typing import Any

from django.db.models import Model, Q, QuerySet

PLATFORM = "platform"
SHARED = "shared"

_CLIENT = "client:"
_USER = "user:"
_PUBLIC = "public:"

RULES: dict[str, tuple[str, ...] | str] = {
    "auth.user": PLATFORM,
    "auth.group": PLATFORM,
    "accounts.workerprofile": PLATFORM,
    "axes.accessattempt": PLATFORM,
    "accounts.robotclient": ("client:",),
    "accounts.robottoken": ("client:client",),
    "media.image": ("client:uploads__client",),
    "media.imageupload": ("client:client",),
    "webhooks.webhookdelivery": ("client:client",),
    "labels.attributegroup": ("client:owner", "public:owner"),
    "labels.attribute": ("client:group__owner", "public:group__owner"),
    "labels.label": ("client:owner",),
    "labels.labelattributecount": ("client:label__owner",),
    "labels.match": ("client:label__owner",),
    "labels.rateestimate": SHARED,
    "hits.campaign": ("user:owner_user", "client:owner_client"),
    "hits.hit": ("user:campaign__owner_user", "client:campaign__owner_client"),
    "hits.assignment": ("user:hit__campaign__owner_user", "client:hit__campaign__owner_client"),
    "hits.qualificationtype": ("user:owner_user", "client:owner_client"),
    "hits.qualificationquestion": (
        "user:qualification_type__owner_user",
        "client:qualification_type__owner_client",
    ),
    "hits.qualificationscore": (
        "user:qualification_type__owner_user",
        "client:qualification_type__owner_client",
    ),
    "hits.qualificationrequirement": ("user:campaign__owner_user", "client:campaign__owner_client"),
    "hits.goldresult": ("user:campaign__owner_user", "client:campaign__owner_client"),
    "hits.ledgerentry": ("user:campaign__owner_user", "client:campaign__owner_client"),
    "hits.workerblock": ("user:requester_user", "client:requester_client"),
    "hits.supervisorgrant": ("user:requester_user", "client:requester_client"),
    "hits.adjudication": ("user:campaign__owner_user", "client:campaign__owner_client"),
    "hits.pipeline": ("user:owner_user", "client:owner_client"),
    "tilegame.gamesession": PLATFORM,
    "tilegame.sessiontile": PLATFORM,
    "tilegame.movebatch": PLATFORM,
    "tilegame.refusedsubmission": PLATFORM,
    "tilegame.playerstats": PLATFORM,
    "tilegame.honeypotresult": PLATFORM,
    "tilegame.heldbacklabel": PLATFORM,
    "tilegame.honeypotpool": ("client:owner", "public:owner"),
    "learning.goalmodelversion": SHARED,
    "jobs.robotjob": ("client:client",),
}


class NoTenancyRule(LookupError):
    """A model without a rule: every shown model must have one (see RULES)."""


def rule_of(model: type[Model] | Model) -> tuple[str, ...] | str:
    key = model._meta.label_lower
    try:
        return RULES[key]
    except KeyError:
        raise NoTenancyRule(f"crowdplatform.core.tenancy has no rule for {key}") from None


def _join(path: str, tail: str) -> str:
    return f"{path}__{tail}" if path else tail


def user_q(user: Any, model: type[Model] | Model, *, owned_only: bool = False) -> Q | None:
    """What ``user`` may see of ``model`` as a filter; ``Q()`` for all, ``None`` for nothing.

    ``owned_only`` leaves out the platform's public rows (what the user may change).
    """
    if getattr(user, "is_superuser", False):
        return Q()
    rule = rule_of(model)
    if rule == SHARED:
        return Q() if getattr(user, "is_staff", False) and not owned_only else None
    if rule == PLATFORM or not getattr(user, "is_authenticated", False):
        return None
    q = Q()
    for entry in rule:
        if entry.startswith(_CLIENT):
            q |= Q(**{_join(entry[len(_CLIENT) :], "owner"): user})
        elif entry.startswith(_USER):
            q |= Q(**{entry[len(_USER) :]: user})
        elif not owned_only and getattr(user, "is_staff", False):
            q |= Q(**{f"{entry[len(_PUBLIC) :]}__isnull": True})
    return q


def client_q(client: Any, model: type[Model] | Model) -> Q | None:
    """What a robot client may see of ``model``: the objects it owns (never shared ones)."""
    rule = rule_of(model)
    if isinstance(rule, str):
        return None
    q = Q()
    found = False
    for entry in rule:
        if entry.startswith(_CLIENT):
            path = entry[len(_CLIENT) :]
            q |= Q(pk=client.pk) if not path else Q(**{path: client})
            found = True
    return q if found else None


def visible_to_user(qs: QuerySet, user: Any) -> QuerySet:
    q = user_q(user, qs.model)
    if q is None:
        return qs.none()
    return qs.filter(q).distinct() if q else qs


def visible_to_client(qs: QuerySet, client: Any) -> QuerySet:
    q = client_q(client, qs.model)
    if q is None:
        return qs.none()
    return qs.filter(q).distinct()


def user_may_see(user: Any, obj: Model) -> bool:
    return visible_to_user(type(obj)._default_manager.filter(pk=obj.pk), user).exists()


def user_owns(user: Any, obj: Model) -> bool:
    """Whether ``user`` may change ``obj`` (their own or their robots'; not public rows)."""
    q = user_q(user, obj, owned_only=True)
    if q is None:
        return False
    return type(obj)._default_manager.filter(q, pk=obj.pk).exists()


class TenantAdminMixin:
    """Admin mixin: lists, change pages and foreign-key choices show only what the
    signed-in requester may see; platform-only models are hidden from requesters."""

    def get_queryset(self, request):
        return visible_to_user(super().get_queryset(request), request.user)  # type: ignore[misc]

    def _platform_only(self, request) -> bool:
        return rule_of(self.model) == PLATFORM and not request.user.is_superuser  # type: ignore[attr-defined]

    def has_module_permission(self, request) -> bool:
        if self._platform_only(request):
            return False
        return super().has_module_permission(request)  # type: ignore[misc]

    def has_view_permission(self, request, obj=None) -> bool:
        if self._platform_only(request):
            return False
        return super().has_view_permission(request, obj)  # type: ignore[misc]

    def has_change_permission(self, request, obj=None) -> bool:
        if self._platform_only(request):
            return False
        if obj is not None and not user_owns(request.user, obj):
            return False  # shared or public rows are read-only for requesters
        return super().has_change_permission(request, obj)  # type: ignore[misc]

    def has_delete_permission(self, request, obj=None) -> bool:
        if self._platform_only(request):
            return False
        if obj is not None and not user_owns(request.user, obj):
            return False
        return super().has_delete_permission(request, obj)  # type: ignore[misc]

    def _limit(self, db_field, request, kwargs) -> None:
        related = db_field.related_model
        try:
            rule_of(related)
        except NoTenancyRule:
            return
        base = kwargs.get("queryset")
        if base is None:
            base = related._default_manager.all()
        kwargs["queryset"] = visible_to_user(base, request.user)

    def formfield_for_foreignkey(self, db_field, request, **kwargs):
        self._limit(db_field, request, kwargs)
        return super().formfield_for_foreignkey(db_field, request, **kwargs)  # type: ignore[misc]

    def formfield_for_manytomany(self, db_field, request, **kwargs):
        self._limit(db_field, request, kwargs)
        return super().formfield_for_manytomany(db_field, request, **kwargs)  # type: ignore[misc]


class TenantInlineMixin(TenantAdminMixin):
    """The same rule for inlines (their rows and their choices)."""
