"""Per-caller API throttles: a person by their account, a robot by its client."""

from __future__ import annotations

from rest_framework.throttling import UserRateThrottle

from crowdplatform.accounts.authentication import RobotPrincipal


class CallerRateThrottle(UserRateThrottle):
    """``API_THROTTLE_USER`` per person, ``API_THROTTLE_ROBOT`` per robot client.

    Each robot has its own bucket (the key is the robot's principal, ``robot-<id>``), so
    two robots of one owner, and the owner's browser, never share one.
    """

    def allow_request(self, request, view) -> bool:
        self.scope = "robot" if isinstance(request.user, RobotPrincipal) else "user"
        self.rate = self.get_rate()
        self.num_requests, self.duration = self.parse_rate(self.rate)
        return super().allow_request(request, view)
