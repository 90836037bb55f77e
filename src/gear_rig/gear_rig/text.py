"""Echoing user input in error messages (ROS-free): one line, a readable length.

Every error message of the suite that quotes what a user wrote (a CSV value, a rig field, a
command-line value) quotes it through :func:`echo`, and every one-line error is bounded by
:func:`one_line`, so a 200 MB CSV cell or a multi-line YAML parser message never reaches a
terminal or the ROS log whole.
"""
from __future__ import annotations

ECHO_CHARS = 40
"""Characters of an echoed value kept before it is cut."""
LINE_CHARS = 400
"""Characters of a whole error line kept before it is cut."""


def _cut(text: str, limit: int) -> str:
    """``text`` cut to about ``limit`` characters, saying how long it was."""
    if len(text) <= limit:
        return text
    return f'{text[:limit]}... ({len(text)} characters)'


def echo(value: object, limit: int = ECHO_CHARS, quote: bool = True) -> str:
    """``repr(value)`` (or ``str`` without ``quote``) as one line of about ``limit`` characters.

    Args:
        value: What the user wrote (a string, a number, a parsed YAML value).
        limit: Characters of the value kept; a longer one ends in ``... (N characters)``.
        quote: Quote it as ``repr`` does; False echoes a string as written.

    Returns:
        The value, e.g. ``'12x'`` or ``'aaaa'... (209715200 characters)``.
    """
    show = repr if quote else str
    if isinstance(value, str) and len(value) > limit:
        # Cut before repr: a huge string is never copied whole.
        return f'{show(value[:limit])}... ({len(value)} characters)'
    return _cut(' '.join(show(value).split()), limit + 2)


def one_line(text: object, limit: int = LINE_CHARS) -> str:
    """``text`` with its whitespace collapsed to single spaces, cut to about ``limit``.

    Args:
        text: A message or an exception.
        limit: Characters kept; a longer message ends in ``... (N characters)``.

    Returns:
        One line, never empty for a non-empty message.
    """
    s = text if isinstance(text, str) else str(text)
    if len(s) > 64 * limit:  # never split a huge message whole
        s = s[:64 * limit]
    return _cut(' '.join(s.split()), limit)
