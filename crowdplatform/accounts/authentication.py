"""DRF authentication for robot clients: ``Authorization: Token <token>``."""

from __future__ import annotations

from drf_spectacular.extensions import OpenApiAuthenticationExtension
from rest_framework import authentication, exceptions

from .selectors import token_lookup
from .services import robot_token_touch


class RobotTokenAuthentication(authentication.BaseAuthentication):
    """Authenticates a robot client's token.

    ``request.user`` becomes the client's owner and ``request.auth`` the RobotToken, so
    views find the client with ``request.auth.client`` (see ``robot_client_of``).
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
        return (token.client.owner, token)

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
