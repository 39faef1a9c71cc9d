"""Text that may reach the database: no NUL characters, no lone surrogates.

PostgreSQL stores neither: a NUL (U+0000) in a ``text`` column or a ``\\u0000`` in a
``jsonb`` value is refused at insert, and a lone surrogate (U+D800..U+DFFF, which JSON's
``\\uD83D`` escape produces without its pair) cannot even be encoded as UTF-8. Either one
turns into a 500 deep inside a service, long after the request was accepted. This module
is the one check, applied at the edge of every request (``crowdplatform.core.parsers`` for
API bodies, ``crowdplatform.middleware`` for query strings and page forms) and called by
the HIT kinds' validators for text they decode themselves.

PURE: imports nothing of Django, so kind validators and plain-data code can use it.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from typing import Any

#: A character no text column takes.
_UNSAFE = re.compile("[\x00\ud800-\udfff]")
#: In raw JSON text, an escape that may decode to one (a valid surrogate pair matches too:
#: :func:`find_unsafe_text` then decides). JSON has no other way to write either.
_UNSAFE_ESCAPE = re.compile(r"\\u(?:0000|[dD][89a-fA-F][0-9a-fA-F]{2})")
#: A field name in an error message is cut to this many characters.
MAX_NAME_SHOWN = 40

NUL_MESSAGE = "must not contain NUL characters (U+0000)."


class UnsafeText(ValueError):
    """``field`` (a path such as ``payloads[3].title``) holds a character no column takes."""

    def __init__(self, field: str, problem: str) -> None:
        super().__init__(f"{field}: {problem}")
        self.field = field
        self.problem = problem


def text_problem(value: str) -> str | None:
    """Why ``value`` cannot be stored, as the end of a sentence naming the field, or None.

    One C-level regex scan; no copy of the string.
    """
    found = _UNSAFE.search(value)
    if found is None:
        return None
    if found.group() == "\x00":
        return NUL_MESSAGE
    return (
        f"must not contain a lone surrogate (U+{ord(found.group()):04X}): send text as UTF-8, "
        "or a character outside the Basic Multilingual Plane as a \\uD8xx\\uDCxx pair."
    )


def check_text(value: str, *, field: str) -> str:
    """``value`` unchanged, or :class:`UnsafeText` naming ``field``."""
    problem = text_problem(value)
    if problem is not None:
        raise UnsafeText(field, problem)
    return value


def shown_name(name: str) -> str:
    """``name`` as it can appear in a message: unsafe characters escaped, at most
    :data:`MAX_NAME_SHOWN` characters."""
    if len(name) > MAX_NAME_SHOWN:
        name = name[:MAX_NAME_SHOWN] + "…"
    return _UNSAFE.sub(lambda m: f"\\u{ord(m.group()):04x}", name)


def child_path(parent: str, key: str | int) -> str:
    """``payloads`` + 3 → ``payloads[3]``; ``payloads[3]`` + ``title`` → ``payloads[3].title``."""
    if isinstance(key, int):
        return f"{parent}[{key}]"
    name = shown_name(key)
    return f"{parent}.{name}" if parent else name


def may_hold_unsafe_json(text: str) -> bool:
    """Whether raw JSON ``text`` has an escape that can decode to an unsafe character.

    False means no decoded string can hold one (a raw NUL is already invalid JSON and a
    raw surrogate is not valid UTF-8), so the value need not be walked.
    """
    return _UNSAFE_ESCAPE.search(text) is not None


#: A path to a value as a linked list, (parent, key): built in O(1) per step, rendered
#: (by :func:`_render`) only for the value reported.
_Path = tuple[Any, str | int] | None


def _render(path: _Path, root: str) -> str:
    """The path as :func:`child_path` would spell it, in time linear in its length."""
    keys: list[str | int] = []
    while path is not None:
        path, key = path
        keys.append(key)
    parts = [root] if root else []
    for key in reversed(keys):
        if isinstance(key, int):
            parts.append(f"[{key}]")
        else:
            parts.append(("." if parts else "") + shown_name(key))
    return "".join(parts) or "non_field_errors"


def find_unsafe_text(value: Any, *, root: str = "") -> UnsafeText | None:
    """The first unsafe string in ``value`` in document order (keys included), or None.

    ``value`` is decoded JSON: dicts, lists and tuples, strings, anything else is left
    alone. Iterative (an explicit stack), so any nesting depth is fine, and linear in the
    size of ``value``.
    """
    stack: list[tuple[_Path, Any]] = [(None, value)]
    while stack:
        path, item = stack.pop()
        if isinstance(item, str):
            problem = text_problem(item)
            if problem is not None:
                return UnsafeText(_render(path, root), problem)
        elif isinstance(item, Mapping):
            children: list[tuple[_Path, Any]] = []
            for key, child in item.items():
                name = key if isinstance(key, str) else str(key)
                problem = text_problem(name)
                if problem is not None:
                    return UnsafeText(_render((path, name), root), "field name " + problem)
                children.append(((path, name), child))
            stack.extend(reversed(children))
        elif isinstance(item, list | tuple):
            stack.extend(((path, i), item[i]) for i in range(len(item) - 1, -1, -1))
    return None


def find_unsafe_form(
    fields: Iterable[tuple[str, Iterable[Any]]], file_names: Iterable[tuple[str, str]] = ()
) -> UnsafeText | None:
    """The first unsafe name or value of a form (``QueryDict.lists()``), or None.

    ``file_names`` are ``(field, uploaded file name)`` pairs.
    """
    for name, values in fields:
        problem = text_problem(name)
        if problem is not None:
            return UnsafeText(shown_name(name), "field name " + problem)
        for value in values:
            if isinstance(value, str):
                problem = text_problem(value)
                if problem is not None:
                    return UnsafeText(shown_name(name), problem)
    for name, file_name in file_names:
        problem = text_problem(file_name)
        if problem is not None:
            return UnsafeText(shown_name(name), "file name " + problem)
    return None
