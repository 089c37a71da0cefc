"""The one exception type for user mistakes.

A `UserError` is a problem with the user's input (config, file, task), not a bug: the CLI and
the workflow scripts print its message as one line on stderr and exit non-zero, without a
traceback. The message names the file, the field and the problem, e.g.
``config/maps/grid20.txt: line 4 has 19 cells, expected 20``.
"""


class UserError(Exception):
    """A mistake in the user's input; the message is shown as one line."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))
