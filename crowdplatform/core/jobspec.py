"""A robot job to dispatch when something finishes: the ``on_accept_job`` of a label
request and the ``on_finish_job`` of a campaign.

The label system and the HIT machinery sit below ``robots.jobs`` and may not import it,
so the shape of such a job is defined here, once, for both of them; the job is created
by enqueuing the ``jobs.create`` task by name (``robots/jobs/tasks.py``), with an
idempotency key made of the trigger (``label:<id>:accepted``, ``campaign:<id>:finished``)
so a trigger that fires twice makes one job.

A job spec is a JSON object ``{"kind": <one of JOB_KINDS>, "payload": {...}}`` (payload
optional, a JSON object of at most :data:`MAX_PAYLOAD_BYTES`). The platform adds what
the trigger produced to the payload when it dispatches the job (``"label": {...}`` or
``"campaign": {...}``), so the robot can act without another request.

The dispatch is at least once: the trigger enqueues ``jobs.create`` after its commit
(the fast path), and because an enqueue can be lost (the broker down, a worker killed
between the commit and the enqueue), each app also registers a *trigger source* here
(:func:`register_trigger_source`, in its ``AppConfig.ready()``): a function listing the
:class:`JobTrigger` s that fired since a given time. The beat task
``jobs.dispatch_fired`` asks every source and creates the jobs whose key is missing
(``robots.jobs.services.jobs_dispatch_fired``). The key makes both paths one job.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from drf_spectacular.utils import extend_schema_field
from rest_framework import serializers

from crowdplatform.core.errors import InvalidInput

#: The kinds of ``robots.jobs.models.RobotJob.Kind`` (a test keeps the two in step).
JOB_KINDS: tuple[str, ...] = ("build_model", "sort_bottle", "grasp_object", "generic")
#: Largest payload a spec may carry (compact JSON, bytes); the trigger adds a little.
MAX_PAYLOAD_BYTES = 16 * 1024
#: Keys the platform fills in itself: a spec may not set them.
RESERVED_KEYS = ("label", "campaign")


def job_spec_check(value: Any, *, field: str) -> dict[str, Any] | None:
    """``value`` as a clean job spec ``{"kind", "payload"}``, ``None`` for none, or
    :class:`InvalidInput` naming ``field``."""
    if value is None or value == {}:
        return None
    if isinstance(value, str | bytes):
        try:
            value = json.loads(value)
        except ValueError:
            raise InvalidInput("Must be a JSON object.", field=field) from None
        if value is None:
            return None
    if not isinstance(value, dict):
        raise InvalidInput('Must be a JSON object {"kind": ..., "payload": {...}}.', field=field)
    unknown = sorted(set(value) - {"kind", "payload"})
    if unknown:
        raise InvalidInput(
            f"Unknown key(s) {', '.join(map(repr, unknown))}: give kind and payload.", field=field
        )
    kind = value.get("kind")
    if kind not in JOB_KINDS:
        raise InvalidInput(f"kind: choose one of {', '.join(JOB_KINDS)}.", field=field)
    payload = value.get("payload", {})
    if payload is None:
        payload = {}
    if not isinstance(payload, dict):
        raise InvalidInput("payload: must be a JSON object.", field=field)
    reserved = [key for key in RESERVED_KEYS if key in payload]
    if reserved:
        raise InvalidInput(
            f"payload: {', '.join(map(repr, reserved))} is filled in by the platform.", field=field
        )
    try:
        size = len(json.dumps(payload, separators=(",", ":"), allow_nan=False).encode("utf-8"))
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"payload: not valid JSON ({exc}).", field=field) from None
    if size > MAX_PAYLOAD_BYTES:
        raise InvalidInput(
            f"payload: at most {MAX_PAYLOAD_BYTES} bytes of JSON ({size} given).", field=field
        )
    return {"kind": kind, "payload": payload}


JOB_SPEC_SCHEMA: dict[str, Any] = {
    "type": "object",
    "nullable": True,
    "properties": {
        "kind": {"type": "string", "enum": list(JOB_KINDS)},
        "payload": {"type": "object", "additionalProperties": True},
    },
    "required": ["kind"],
    "additionalProperties": False,
}


@extend_schema_field(JOB_SPEC_SCHEMA)
class JobSpecField(serializers.Field):
    """A job spec in a request body: a JSON object, or (in a multipart form) its JSON text."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("required", False)
        kwargs.setdefault("allow_null", True)
        kwargs.setdefault(
            "help_text",
            'A robot job to create for you when this finishes: {"kind": '
            + " | ".join(JOB_KINDS)
            + ', "payload": {...}} (in a multipart form: that object as JSON text).',
        )
        super().__init__(**kwargs)

    def to_internal_value(self, data: Any) -> dict[str, Any] | None:
        try:
            return job_spec_check(data, field=self.field_name or "job")
        except InvalidInput as exc:
            raise serializers.ValidationError(exc.detail) from None

    def to_representation(self, value: Any) -> Any:
        return value


@dataclass(frozen=True)
class JobTrigger:
    """A job a trigger asks for: the arguments of ``jobs.create``."""

    client_id: int
    kind: str
    key: str
    payload: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    def task_kwargs(self) -> dict[str, Any]:
        return {
            "client_id": self.client_id,
            "kind": self.kind,
            "key": self.key,
            "payload": self.payload,
            "source": self.source,
        }


TriggerSource = Callable[[datetime], Iterable[JobTrigger]]
_SOURCES: dict[str, TriggerSource] = {}


def register_trigger_source(name: str, source: TriggerSource) -> None:
    """Register (once per ``name``) a function listing the triggers fired since a time."""
    _SOURCES[name] = source


def trigger_sources() -> dict[str, TriggerSource]:
    return dict(_SOURCES)


__all__ = [
    "JOB_KINDS",
    "MAX_PAYLOAD_BYTES",
    "JobSpecField",
    "JobTrigger",
    "job_spec_check",
    "register_trigger_source",
    "trigger_sources",
]
