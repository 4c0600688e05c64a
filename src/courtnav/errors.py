"""The one exception type that the command line turns into a one-line message.

Library functions raise ValueError for bad arrays; readers of user files raise UserError
naming the file, and the CLI prints it without a traceback and exits non-zero.
"""


class UserError(Exception):
    """A mistake in what the user gave (a path, a file's content, an option)."""
