"""User-facing errors.

Library code raises these; only the CLI turns them into a one-line message and exit code 2.
"""

from __future__ import annotations


class RampmergeError(Exception):
    """Base class for errors caused by the user's input or environment, not by a bug."""


class ConfigError(RampmergeError, ValueError):
    """A configuration value is invalid.

    The message always names the field, the offending value and what is allowed, so the CLI can print it
    as one line.
    """

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field}: {value!r} is invalid; allowed: {allowed}")


class SumoError(RampmergeError):
    """SUMO is missing, mismatched, or one of its tools failed (message carries the tool's stderr)."""
