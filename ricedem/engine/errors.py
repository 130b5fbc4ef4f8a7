"""Errors raised by the engine."""


class InstabilityError(RuntimeError):
    """The run became unstable (NaN, too deep an overlap, a body leaving the domain).

    `last_good` is a dict with the state of the last checked good step (or None).
    """

    def __init__(self, message, step=None, body=None, cause=None, last_good=None):
        super().__init__(message)
        self.step = step
        self.body = body
        self.cause = cause
        self.last_good = last_good


class TimeStepError(ValueError):
    """dt above the allowed fraction of the Rayleigh time (and not forced)."""
