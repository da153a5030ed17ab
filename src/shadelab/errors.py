"""The one exception type a user's mistake raises.

Every bad input (a broken mesh, a wrong field, NaN, a missing file) becomes a
``ShadelabError`` whose message names the file, the field and what is wrong.
The command line prints it as one line and exits with status 2.
"""
from __future__ import annotations


class ShadelabError(ValueError):
    """A user's mistake: ``file: field: what is wrong``."""

    def __init__(self, message: str, *, file: str | None = None, field: str | None = None):
        self.file = file
        self.field = field
        self.reason = message
        parts = [p for p in (file, field) if p]
        super().__init__(": ".join(parts + [message]))
