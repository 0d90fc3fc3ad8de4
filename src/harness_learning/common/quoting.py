"""Quoting input values in error messages: the package's one implementation.

Every error names the field and the value; a value is repeated in at most ``QUOTE_LIMIT``
characters (the cut noted with the full length), and the text is safe to serialise as UTF-8.
"""

from __future__ import annotations

__all__ = ["QUOTE_LIMIT", "quote", "quote_repr"]

QUOTE_LIMIT = 200  # most characters of any input repeated in a message


def quote(value: object, limit: int = QUOTE_LIMIT) -> str:
    """str(value) cut to limit characters (the cut noted) and safe to serialise as UTF-8."""
    text = str(value)
    if len(text) > limit:
        text = f"{text[:limit]}... ({len(text)} characters)"
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def quote_repr(value: object, limit: int = QUOTE_LIMIT) -> str:
    """repr(value) quoted as :func:`quote` does (strings keep their quotes: 'deep')."""
    return quote(repr(value), limit)
