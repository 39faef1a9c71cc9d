"""Why the HIT machinery refused a worker's request (shown as a message, or a 4xx)."""

from __future__ import annotations

from crowdplatform.core.errors import Conflict


class HitRefused(Conflict):
    """A worker may not do this now. ``code`` is stable, ``message`` is for people.

    Codes: ``paused``, ``closed`` (draft or finished), ``expired`` (campaign lifetime or
    assignment deadline over), ``blocked``, ``not_qualified``, ``already_done``, ``full``,
    ``not_active`` (the assignment is no longer accepted), ``retake`` (a qualification test
    cannot be taken again yet).

    An application :class:`~crowdplatform.core.errors.Conflict` (a 409 with the code when
    it reaches the API); the worker pages show ``message``.
    """

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message, code=code)
        self.message = message
