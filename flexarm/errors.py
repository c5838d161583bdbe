"""Errors about the user's input. The command line turns any of these into a one-line message on
stderr and exit status 2 (never a traceback)."""


class InputError(ValueError):
    """Bad input: an arm file, a recording, a loadings table, a command-line value.

    str() must name the file, the line where known, and the field."""


class ArmFileError(InputError):
    """A mistake in an arm file; str() is `file:line: field: message`."""

    def __init__(self, path, line, fieldname, message):
        self.path, self.line, self.field, self.message = str(path), line, fieldname, message
        super().__init__(located(self.path, line, fieldname, message))


def located(path, line, fieldname, message) -> str:
    where = f"{path}:{line}" if line else str(path)
    return f"{where}: {fieldname}: {message}" if fieldname else f"{where}: {message}"
