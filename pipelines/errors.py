"""The one error type the command line turns into a single line and exit status 2."""


class InputError(Exception):
    """Bad usage or unusable input; the message is one line naming the file or option and the fix."""
