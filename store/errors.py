"""Errors of the service layer, typed by what went wrong (the server maps each to one HTTP status)."""

from __future__ import annotations

from alignav.models.errors import AlignavError


class NotFound(AlignavError):
    """An ID that names nothing stored."""


class Conflict(AlignavError):
    """The request is valid but the state does not allow it yet (no deployment, model not trained)."""


class PreconditionFailed(AlignavError):
    """A stale revision: someone else changed the resource since the client read it."""


class PreconditionRequired(AlignavError):
    """A change that must name the revision it is based on (If-Match) did not."""


class InvalidRequest(AlignavError):
    """Well-formed but unacceptable content: a ranking naming unknown clusters, an unknown profile."""


class BadInput(AlignavError):
    """Bytes that are not what they claim: a corrupt image or bag."""


class UnsupportedMedia(AlignavError):
    """Bytes of a format the route does not take (a BMP or TIFF frame where JPEG or PNG is documented)."""


class TooLarge(AlignavError):
    """An upload over the configured size limit."""


class QueueUnavailable(AlignavError):
    """The job queue could not take the job; nothing was changed. Trying again later may work."""

    retriable = True


class Overloaded(AlignavError):
    """More cost queries wait than the server takes: refused at once rather than answered late."""

    retriable = True


class Superseded(AlignavError):
    """A query a newer one of the same robot took the place of, before it was run."""

    retriable = True


class JobCancelled(AlignavError):
    """Raised inside a job when its cancellation was requested."""


class JobLost(AlignavError):
    """Raised inside a job whose claim was taken away (a reaper re-queued it): the run must stop."""

    retriable = True


class SchemaTooNew(AlignavError):
    """The metadata DB was written by a newer alignav, at a schema version this one does not know."""


class SchemaUpgradeFailed(AlignavError):
    """A step upgrading the metadata DB failed; the DB is left at the version before that step."""
