"""Per-caller API throttles: a person by their account, a robot by its client.

Every API throttle **fails open**: when the cache holding the counters (Redis) cannot be
reached, the request is let through and a warning logged, rather than refused or
answered with a 500 (docs/architecture.md, "Errors"). Log-in protection is not a
throttle: django-axes keeps its counts in the database and stays closed.
"""

from __future__ import annotations

import logging

from rest_framework import throttling

from crowdplatform.accounts.authentication import RobotPrincipal
from crowdplatform.core.outages import CACHE_ERRORS

logger = logging.getLogger(__name__)


class FailOpenThrottle(throttling.SimpleRateThrottle):
    """Mixin for a cache-backed DRF throttle: an unreachable cache allows the request."""

    def allow_request(self, request, view) -> bool:
        try:
            return super().allow_request(request, view)
        except CACHE_ERRORS as exc:
            logger.warning(
                "%s: the cache is unreachable, request allowed (%r)", type(self).__name__, exc
            )
            return True


class AnonRateThrottle(FailOpenThrottle, throttling.AnonRateThrottle):
    """``API_THROTTLE_ANON`` per anonymous address, failing open."""


class UserRateThrottle(FailOpenThrottle, throttling.UserRateThrottle):
    """DRF's per-user throttle failing open (a base for scoped per-caller throttles)."""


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
