"""Errors of the experiment package that a user can fix."""


class SessionError(Exception):
    """Bad stimulus set, existing participant data, bad options: printed as one line by the CLI."""
