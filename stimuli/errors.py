"""Errors of the stimuli package that a user can fix (bad logs, bad settings)."""


class StimuliError(Exception):
    """Base class: the CLI prints these as one line, without a traceback."""


class LogError(StimuliError):
    """A game log could not be read: the message names the file, the place and what was expected."""

    def __init__(self, path, message, line=None, column=None):
        self.path = str(path)
        self.line = line
        self.column = column
        where = self.path
        if line is not None:
            where += f":{line}"
            if column is not None:
                where += f":{column}"
        super().__init__(f"{where}: {message}")
