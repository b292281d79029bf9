"""The error types every zenswarm entry point knows how to print as one line.

Libraries raise these (or plain ``ValueError``) with a message that names the offending field or
condition; the CLI prints ``error: <message>`` and exits non-zero, with the traceback behind ``-v``.
"""


class ZenswarmError(ValueError):
    """A user-facing problem: bad input, bad file, impossible request."""


class ScenarioError(ZenswarmError):
    """A scenario or settings file that does not validate; the message names file, line and key."""
