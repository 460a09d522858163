"""One-line messages: long values cut, control characters escaped. No import at all.

The lowest floor of the package: every error class (ConfigError, ModelError and SpecError,
BagError, DialectError, DocumentError), the nodes' [FATAL] lines, the CLI's ``error()`` and
the simulator's rejection lines cut what they quote here, so that a 900 kB name in an input
gives a line of a few hundred characters, never a 900 kB "one line".
"""

from __future__ import annotations

#: Longest text of a value quoted in a line (a name, a path, a key).
MAX_QUOTE = 200
#: Longest part of a message (a field's reason, a whole error of a node).
MAX_LINE = 1000


def cut(text: str, limit: int = MAX_QUOTE) -> str:
    """``text`` cut to at most ``limit`` characters, saying how much was left out.

    Idempotent (a cut text is within the limit), so a cut message that is cut again (an
    error rebuilt from its parts after a pickle) stays as it was.
    """
    if len(text) <= limit:
        return text
    keep = max(0, limit - len(f"... ({len(text)} more characters)"))
    return f"{text[:keep]}... ({len(text) - keep} more characters)"


class FieldError(ValueError):
    """An input that is not acceptable, in one line: what (``field``) and why (``reason``),
    both bounded. Survives pickling as itself (raised in a process pool or a Dask worker, it
    reaches the caller whole, not as a broken pool). The base of ModelError, ConfigError and
    DocumentError; ``format`` is how each says it."""

    def __init__(self, field: str, reason: str) -> None:
        self.field = cut(field)
        self.reason = line(reason)
        super().__init__(self.format())

    def format(self) -> str:
        """The one line (``field: reason``)."""
        return f"{self.field}: {self.reason}"

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        return (type(self), (self.field, self.reason))


def _escape(char: str) -> str:
    return char.encode("unicode_escape").decode("ascii")


def line(text: str, limit: int = MAX_LINE) -> str:
    """``text`` as one bounded line: control characters (a newline, an escape sequence for
    the terminal) written as escapes, then cut to ``limit`` characters."""
    head = text[:limit]  # bounded work whatever the size of text
    if not head.isprintable():
        head = "".join(c if c.isprintable() else _escape(c) for c in head)
    rest = len(text) - limit
    if rest <= 0:
        return cut(head, limit)
    keep = max(0, limit - len(f"... ({rest + len(head)} more characters)"))
    return f"{head[:keep]}... ({rest + len(head) - keep} more characters)"
