"""Exceptions that the CLI turns into one line on stderr and exit status 2."""


class StylizeError(Exception):
    """Bad input from the user: a preset, a file, a size. The message names the problem."""


class PresetError(StylizeError):
    """A preset value is missing, malformed or out of range; the message names the field."""


class ImageError(StylizeError):
    """An image cannot be read or written; the message names the file."""


class GLUnavailableError(StylizeError):
    """No OpenGL 4.3 context could be created; the message says what to install."""
