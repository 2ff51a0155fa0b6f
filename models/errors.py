"""Typed errors with a one-line message a user can act on.

Every layer raises these; the CLI prints ``error: <message>`` and exits non-zero, the server maps
them to 4xx answers. ``retriable`` tells a job queue whether trying again could help.
"""

from __future__ import annotations


class AlignavError(Exception):
    """Base of alignav's expected errors (bad input, missing data), as opposed to bugs."""

    retriable = False


class WorldSpecError(AlignavError):
    """A world file that cannot be used: unknown terrain, overlapping regions, bad geometry."""


class ProfileError(AlignavError):
    """A robot profile that cannot be used: missing fields, a camera that never sees the ground."""


class BagError(AlignavError):
    """A recording that cannot be read: truncated, corrupt, or missing a topic the profile needs."""


class DatasetError(AlignavError):
    """A dataset that cannot be built or read."""


class ModelError(AlignavError):
    """A model directory that cannot be created, resumed or read."""
