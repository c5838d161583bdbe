"""Errors about the user's input. The command line turns any of these into a one-line message on
stderr and exit status 2 (never a traceback)."""


class InputError(ValueError):
    """Bad input: an arm file, a recording, a loadings table, a command-line value.

    str() must name the file, the line where known, and the field."""


def located(path, line, fieldname, message) -> str:
    where = f"{path}:{line}" if line else str(path)
    return f"{where}: {fieldname}: {message}" if fieldname else f"{where}: {message}"
