"""DRF authentication for robot clients: ``Authorization: Token <token>``."""

from __future__ import annotations

from drf_spectacular.extensions import OpenApiAuthenticationExtension
from rest_framework import authentication, exceptions

from crowdplatform.accounts.selectors import token_lookup
from crowdplatform.accounts.services import robot_token_touch


class RobotPrincipal:
    """Who a robot token authenticates as: the robot client itself.

    Quacks like an authenticated, unprivileged user for DRF (throttles key on ``pk``,
    which is ``robot-<client id>`` and so never equal to a person's id). It has no
    permissions and is never staff: robots act only through the API.
    """

    is_authenticated = True
    is_anonymous = False
    is_active = True
    is_staff = False
    is_superuser = False

    def __init__(self, client) -> None:
        self.client = client
        self.pk = self.id = f"robot-{client.pk}"

    def get_username(self) -> str:
        return f"robot:{self.client.name}"

    username = property(get_username)

    def has_perm(self, perm, obj=None) -> bool:
        return False

    def has_perms(self, perms, obj=None) -> bool:
        return False

    def has_module_perms(self, app_label) -> bool:
        return False

    def __str__(self) -> str:
        return self.get_username()


class RobotTokenAuthentication(authentication.BaseAuthentication):
    """Authenticates a robot client's token.

    ``request.user`` becomes a :class:`RobotPrincipal` for the client (not its owner's
    user account), so throttles and "per caller" limits count each robot on its own, apart
    from its owner's browser and from the owner's other robots; ``request.auth`` is the
    RobotToken (views find the client with ``robot_client_of``).
    """

    keyword = "Token"

    def authenticate(self, request):
        header = authentication.get_authorization_header(request).split()
        if not header:
            return None
        if header[0].lower() != self.keyword.lower().encode():
            # The usual mistakes of a new client; any other scheme (e.g. Basic from a proxy
            # in front of a staging site) is left alone for the session to authenticate.
            if header[0].lower() == b"bearer" or len(header) == 1:
                raise exceptions.AuthenticationFailed(
                    "Send the token as 'Authorization: Token <token>' (the scheme is Token)."
                )
            return None
        if len(header) != 2:
            raise exceptions.AuthenticationFailed(
                "Invalid token header: use 'Authorization: Token <token>'."
            )
        try:
            raw = header[1].decode("ascii")
        except UnicodeError as exc:
            raise exceptions.AuthenticationFailed("Invalid token header.") from exc
        token = token_lookup(raw=raw)
        if token is None:
            raise exceptions.AuthenticationFailed("Invalid or revoked token.")
        if not token.client.owner.is_active:
            raise exceptions.AuthenticationFailed("The owner of this robot client is inactive.")
        robot_token_touch(token=token)
        return (RobotPrincipal(token.client), token)

    def authenticate_header(self, request) -> str:
        return self.keyword


class RobotTokenScheme(OpenApiAuthenticationExtension):
    target_class = "crowdplatform.accounts.authentication.RobotTokenAuthentication"
    name = "robotToken"

    def get_security_definition(self, auto_schema):
        return {
            "type": "apiKey",
            "in": "header",
            "name": "Authorization",
            "description": "Robot client token, sent as `Token <token>`.",
        }
