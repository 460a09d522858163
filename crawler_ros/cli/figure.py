"""A figure's options, shared by ``plot``, ``demo`` and ``sweep``: formats by suffix and the
resolution. No heavy import: every sub-command's parser is built from it at start-up."""

from __future__ import annotations

import argparse

#: Resolution of a PNG figure unless asked otherwise, and the accepted range.
DPI = 110
MAX_DPI = 1200
#: Figure formats by suffix (what matplotlib writes without extra packages).
FORMATS = (".png", ".pdf", ".svg")


def dpi_arg(text: str) -> int:
    """``--dpi``: a whole number in 10..MAX_DPI (argparse says why not)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text[:40]!r}"
                                         ) from None
    if not 10 <= value <= MAX_DPI:
        raise argparse.ArgumentTypeError(f"must be in 10..{MAX_DPI}, got {value}")
    return value
