"""What an unreachable database, cache or broker looks like when it reaches our code.

Such an error is not a bug of the request: the API and the pages answer it with a 503 and
``Retry-After`` (``crowdplatform.core.api.exception_handler``,
``crowdplatform.middleware.ApiJsonErrorsMiddleware``), and the throttles let the request
through (``crowdplatform.accounts.throttles``). Imports no DRF, so the throttles can use it.
"""

from __future__ import annotations

from django.db import InterfaceError, OperationalError

#: Seconds a 503 asks the client to wait before it tries again (``Retry-After``).
RETRY_AFTER_SECONDS = 5

#: Errors meaning the database cannot be reached (a terminated backend, a restart, a
#: full connection table), not that the query was wrong.
DATABASE_ERRORS: tuple[type[Exception], ...] = (OperationalError, InterfaceError)
try:
    from redis.exceptions import ConnectionError as _RedisConnectionError
    from redis.exceptions import TimeoutError as _RedisTimeoutError

    #: Errors meaning Redis (the cache, the throttles' counters) cannot be reached.
    CACHE_ERRORS: tuple[type[Exception], ...] = (_RedisConnectionError, _RedisTimeoutError)
except ImportError:  # pragma: no cover - redis is a dependency
    CACHE_ERRORS = ()
try:
    from kombu.exceptions import OperationalError as _BrokerError

    #: Errors meaning the Celery broker cannot be reached.
    BROKER_ERRORS: tuple[type[Exception], ...] = (_BrokerError,)
except ImportError:  # pragma: no cover - celery is a dependency
    BROKER_ERRORS = ()


def unavailable_service(exc: BaseException) -> str | None:
    """``"database"``, ``"cache"`` or ``"task queue"`` when ``exc`` means that service is
    down (a 503, try again), else None."""
    if isinstance(exc, DATABASE_ERRORS):
        return "database"
    if isinstance(exc, CACHE_ERRORS):
        return "cache"
    if isinstance(exc, BROKER_ERRORS):
        return "task queue"
    return None
