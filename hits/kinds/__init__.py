"""HIT kinds as plug-ins: one module per kind, one registry mapping kind name -> module.

A kind module defines a class implementing :class:`HitKind` and registers an instance
with :func:`register`. The HIT machinery (``hits.services``, ``hits.views``, the admin and
the robot API) knows kinds only through this interface:

- ``validate_config(config)``: the campaign-level, kind-specific inputs (e.g. the build
  kind's data-source label and instruction variant); returns the cleaned config.
- ``validate_payload(payload, config)``: one HIT's item (e.g. what to build); returns the
  cleaned payload.
- ``validate_answer(answer, payload, config)``: a worker's answer; returns the cleaned
  answer. Blank work is refused here.
- ``template``: the task-page template. It is rendered with ``hit``, ``payload``,
  ``config``, ``campaign``, ``assignment`` (or None), ``preview`` (inputs disabled) and
  ``form_action``; its form posts one field, ``answer``, holding the answer as JSON.
- ``render_answer(answer, payload)``: safe HTML showing an answer to a reviewer (admin).
- ``aggregate(payload, answers)``: combine approved answers of one HIT into a result.

Every ``validate_*`` raises :class:`KindValidationError` with ``{field: message}`` so the
API can answer 400 naming the field.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from crowdplatform.core.errors import InvalidInput


class KindValidationError(InvalidInput, ValueError):
    """Bad kind-specific input. ``errors`` maps a field name to a message (or list).

    An :class:`~crowdplatform.core.errors.InvalidInput`: escaping into the API it is a
    400 whose body names every field (``{"payloads[3].cells": ["..."]}``). Still a
    ``ValueError`` for callers that catch that.
    """

    def __init__(self, errors: dict[str, Any]) -> None:
        super().__init__("; ".join(f"{k}: {v}" for k, v in errors.items()))
        self.errors = errors

    def body(self) -> dict[str, Any]:
        return {k: v if isinstance(v, list) else [str(v)] for k, v in self.errors.items()}


@runtime_checkable
class HitKind(Protocol):
    name: str
    label: str
    template: str

    def validate_config(self, config: dict[str, Any]) -> dict[str, Any]: ...

    def validate_payload(self, payload: Any, config: dict[str, Any]) -> dict[str, Any]: ...

    def validate_answer(
        self, answer: Any, payload: dict[str, Any], config: dict[str, Any]
    ) -> dict[str, Any]: ...

    def render_answer(self, answer: dict[str, Any], payload: dict[str, Any]) -> str: ...

    def aggregate(
        self, payload: dict[str, Any], answers: list[dict[str, Any]]
    ) -> dict[str, Any]: ...


_REGISTRY: dict[str, HitKind] = {}
_BUILTIN_LOADED = False


def register(kind: HitKind) -> HitKind:
    if kind.name in _REGISTRY and _REGISTRY[kind.name] is not kind:
        raise ValueError(f"HIT kind {kind.name!r} is registered twice")
    _REGISTRY[kind.name] = kind
    return kind


def _load_builtin() -> None:
    """Import the kind modules shipped with the platform (each registers itself), once.

    A flag, not an empty registry, says whether this ran: a module that imports one kind
    directly (the admin imports ``build``) registers it before the others are loaded.
    """
    import importlib
    import pkgutil

    global _BUILTIN_LOADED
    if _BUILTIN_LOADED:
        return
    _BUILTIN_LOADED = True
    for info in pkgutil.iter_modules(__path__):
        if not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")


def get_kind(name: str) -> HitKind:
    _load_builtin()
    try:
        return _REGISTRY[name]
    except KeyError:
        known = ", ".join(sorted(_REGISTRY))
        raise KindValidationError(
            {"kind": f"unknown HIT kind {name!r} (known kinds: {known})"}
        ) from None


def kind_choices() -> list[tuple[str, str]]:
    _load_builtin()
    return [(k.name, k.label) for k in sorted(_REGISTRY.values(), key=lambda k: k.name)]
