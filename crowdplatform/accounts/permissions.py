"""DRF permission rules shared by the apps."""

from __future__ import annotations

from rest_framework.permissions import BasePermission

from crowdplatform.accounts.models import RobotToken


class IsRobotClient(BasePermission):
    """Only robot clients (token authentication) may call this endpoint."""

    message = (
        "This endpoint is for robot clients: authenticate with 'Authorization: Token <token>'."
    )

    def has_permission(self, request, view) -> bool:
        return isinstance(request.auth, RobotToken)


class IsRobotClientOrStaff(BasePermission):
    message = "This endpoint is for robot clients and staff."

    def has_permission(self, request, view) -> bool:
        if isinstance(request.auth, RobotToken):
            return True
        user = request.user
        return bool(user and user.is_authenticated and user.is_staff)


class IsWorker(BasePermission):
    """A person signed in with a browser session (not a robot token)."""

    message = "This endpoint is for signed-in people, not robot tokens."

    def has_permission(self, request, view) -> bool:
        user = request.user
        return bool(user and user.is_authenticated and not isinstance(request.auth, RobotToken))


class IsVerifiedRobotClient(BasePermission):
    """A robot client the platform has verified (may own attribute groups and ground truth).

    With ``on_object=True`` the check waits for the object, so a stranger still gets the
    404 of an object it cannot see rather than a 403 that reveals it exists.
    """

    message = "Only verified robot clients may do this."

    def __init__(self, *, on_object: bool = False) -> None:
        self.on_object = on_object

    def _verified(self, request) -> bool:
        return isinstance(request.auth, RobotToken) and bool(request.auth.client.verified)

    def has_permission(self, request, view) -> bool:
        return True if self.on_object else self._verified(request)

    def has_object_permission(self, request, view, obj) -> bool:
        return self._verified(request)
