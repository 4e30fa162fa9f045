"""The one exception type the core raises for bad input or a failed analysis."""


class SkelexError(Exception):
    """A problem the user can act on (bad file, not a human body, ...).

    The message says which check failed and, where possible, what to do.
    The command line prints it and exits non-zero; the add-on shows it as
    an operator report.
    """
