"""Exceptions that the CLI turns into one line on stderr and exit status 2, and the server
into a 4xx JSON error.

Messages name the field in the job or the preset (``size: ...``, ``kernel.0.scale.1: ...``),
never the interface: each adapter words the field its own way (``--size`` on the command
line, the JSON key over HTTP), from :attr:`FieldError.field` and :attr:`FieldError.origin`.
The command line's wording, :func:`cli_message`, is here because a cluster run that the
command line starts words its failures the same way.

Example:

>>> from stylize.base.errors import FieldError, cli_message
>>> error = FieldError("uv_scale", "expected a number from 0.01 to 100, got 0", "request")
>>> str(error), error.origin
('uv_scale: expected a number from 0.01 to 100, got 0', 'request')
>>> cli_message(error)  # the command line names the field by its flag
'--uv-scale: expected a number from 0.01 to 100, got 0'
"""


class StylizeError(Exception):
    """Bad input from the user: a preset, a file, a size. The message names the problem.

    Example:

    >>> from stylize import StylizeError, load_preset
    >>> try:
    ...     load_preset("hive", ["density=7"])
    ... except StylizeError as error:
    ...     print(error)
    density: 7 is out of range (allowed 0 to 1)
    """


class PresetError(StylizeError):
    """A preset value is missing, malformed or out of range; the message names the field."""


class FieldError(PresetError):
    """One field's value is wrong: ``str()`` is ``"FIELD: REASON"``.

    ``origin`` says where the value came from: ``"preset"`` (a key of the preset, named by
    its dotted path) or ``"request"`` (a value the caller passed for the job itself, such as
    the output size, named by the job's field name: the CLI shows it as its flag).
    """

    def __init__(self, field: str, reason: str, origin: str = "preset",
                 other: str | None = None):
        self.field = field
        self.reason = reason
        self.origin = origin
        self.other = other
        super().__init__(f"{field}: {self.worded(lambda name: name)}")

    def worded(self, name) -> str:
        """The reason, with the ``{other}`` field it names (a second field of the same
        request) worded by ``name``, as an adapter names its fields."""
        return self.reason.format(other=name(self.other)) if self.other else self.reason

    def requested(self) -> "FieldError":
        """The same error for a value the caller passed (origin ``"request"``)."""
        return FieldError(self.field, self.reason, "request", self.other)


class OverrideError(PresetError):
    """An override (a dotted preset key and a value) cannot be applied: ``key`` is the dotted
    key as given, ``reason`` what is wrong with it."""

    def __init__(self, key: str, reason: str):
        super().__init__(f"{key}: {reason}")
        self.key = key
        self.reason = reason


class NotFound(StylizeError):
    """A named thing (a bundled preset, a sample) does not exist (HTTP 404)."""


class ImageError(StylizeError):
    """An image cannot be read or written; the message names the file."""


class GLUnavailableError(StylizeError):
    """No OpenGL 4.3 context could be created; the message says what to install."""


_FLAGS = {"mapping": "map"}
"""Job fields whose command-line flag has another name."""


def cli_message(exc: StylizeError) -> str:
    """The one line the command line prints for a user error: fields the command line set
    are named by their flag (``--size``, ``--set KEY``), preset keys by their dotted path."""
    if isinstance(exc, OverrideError):
        return f"--set {exc.key}: {exc.reason}"
    if isinstance(exc, FieldError) and exc.origin == "request":
        return f"{_flag(exc.field)}: {exc.worded(_flag)}"
    return str(exc)


def _flag(field: str) -> str:
    """``size`` -> ``--size``, ``uv_scale.0`` -> ``--uv-scale.0``."""
    name, dot, rest = field.partition(".")
    return f"--{_FLAGS.get(name, name).replace('_', '-')}{dot}{rest}"
