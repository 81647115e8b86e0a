"""Errors of the analysis package that a user can fix."""


class AnalysisError(Exception):
    """Bad or inconsistent data files: the message names the file and row."""
