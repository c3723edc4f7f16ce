"""User-facing errors.

Library code raises these; only the CLI turns them into a one-line message and exit code 2. Every type
survives a pickle round-trip, so an error raised in a worker process reaches the parent intact.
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

    def __reduce__(self) -> tuple[type[ConfigError], tuple[str, object, str]]:
        # The default pickles ``self.args`` (the formatted message) and calls ``__init__(message)``, which
        # fails in the receiving process; a multiprocessing pool then waits forever for that result.
        return (type(self), (self.field, self.value, self.allowed))


class SumoError(RampmergeError):
    """SUMO is missing, mismatched, or one of its tools failed (message carries the tool's stderr)."""
