"""The service's error type: a status and a message, never a stack trace."""
from __future__ import annotations

from typing import Any, Mapping


class ServiceError(Exception):
    """An error answered with ``status`` and a message (never a stack trace)."""

    def __init__(self, status: int, message: str, headers: Mapping[str, str] | None = None,
                 extra: Mapping[str, Any] | None = None) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
        self.headers = dict(headers or {})
        self.extra = dict(extra or {})  # more JSON fields beside "detail" (e.g. close_matches)
