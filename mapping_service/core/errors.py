"""A caller's mistake as the service reports it: an HTTP status, what to fix and the field at
fault. Rules (services) raise it as well as routes; ``api.errors`` turns it into JSON."""

from __future__ import annotations


class ApiError(Exception):
    def __init__(self, code: int, message: str, field: str | None = None, headers=None, **extra):
        super().__init__(message)
        self.code, self.message, self.field, self.headers = code, message, field, headers
        self.extra = extra
