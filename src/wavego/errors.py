"""Typed errors for WAVE-Go.

One base class, narrow subclasses. Every error that comes from bad input names the offending
field and quotes its value, so a user can fix the input without reading the source.

``exit_code`` is the status the CLI exits with when the error reaches it (`wavego.cli.main`):
2 when the invocation is unusable (an option, a config value or a file it names: fix the input
and run again), 1 when something failed while running.
"""

from __future__ import annotations

from typing import Any, ClassVar


class WaveGoError(Exception):
    """Base class of every error raised by the package.

    It pickles with the arguments it was made with (not only its message, as `Exception`
    does), so an error raised in a worker process reaches the parent as the same typed error
    with the same message: subclasses take (field, value, reason) and the like, and the
    default pickling would call them with the message alone and fail in the parent."""

    exit_code: ClassVar[int] = 1  # a runtime failure
    _made_with: tuple[tuple[Any, ...], dict[str, Any]]

    def __new__(cls, *args: Any, **kwargs: Any) -> WaveGoError:
        self = super().__new__(cls, *args, **kwargs)
        self._made_with = (args, kwargs)
        return self

    def __reduce__(self) -> tuple[Any, ...]:
        args, kwargs = self._made_with
        return (_remake, (type(self), args, kwargs), self.__dict__)


def _remake(cls: type[WaveGoError], args: tuple[Any, ...], kwargs: dict[str, Any]
            ) -> WaveGoError:
    return cls(*args, **kwargs)


class InvalidValue(WaveGoError, ValueError):
    """A value at a boundary (config, dataclass, file) failed validation."""

    exit_code: ClassVar[int] = 2  # bad input
    def __init__(self, field: str, value: Any, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}={_short(value)}: {reason}")


class ConfigError(InvalidValue):
    """A configuration field is out of range or inconsistent with another field."""


class InvalidAction(InvalidValue):
    """An action given to the environment is NaN, out of range or wrongly shaped."""


class ResetNeeded(WaveGoError, RuntimeError):
    """`step` (or `tick`) was called before `reset`, or after the episode ended."""


class FileLineError(WaveGoError, ValueError):
    """A line of a JSONL file is malformed: the message names the file, line and field."""

    exit_code: ClassVar[int] = 2  # bad input
    def __init__(self, path: str, line: int, field: str, reason: str) -> None:
        self.path = path
        self.line = line
        self.field = field
        self.reason = reason
        super().__init__(f"{path}:{line}: field {field!r}: {reason}")


class EpisodeFileError(FileLineError):
    """An episode file is malformed: the message names the line and the field."""


class LedgerFileError(FileLineError):
    """A run folder's results ledger holds a line that is not a valid row (other than a torn
    last line): the message names the file, the line and the field."""


class InfeasibleEpisode(WaveGoError, RuntimeError):
    """No mode-aware path exists between an episode's start and goal."""


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class ShapeError(InvalidValue):
    """An array crossing a boundary has the wrong number of dimensions or the wrong extent."""


class DtypeError(InvalidValue):
    """An array crossing a boundary has a dtype the receiver cannot use (int where float, ...)."""


class NonFiniteError(InvalidValue):
    """An array or number crossing a boundary holds NaN or Inf."""


class MalformedTaskState(InvalidValue):
    """A semantic task state (eq:semantic-state) from a reasoner does not fit the fixed schema."""

    exit_code: ClassVar[int] = 1  # a reasoner's answer at run time, not the user's input


class AuditFileError(FileLineError):
    """An audit log line is malformed: the message names the file, the line and the field."""


class RouteRecordingFailed(WaveGoError, RuntimeError):
    """The prior traversal of an episode (route memory) could not be recorded: the expert did
    not reach the goal in any attempt. Names the episode."""

    def __init__(self, episode_id: str, reason: str) -> None:
        self.episode_id = episode_id
        self.reason = reason
        super().__init__(f"episode {episode_id}: no route recorded: {reason}")


class DependencyNotInstalled(WaveGoError, ImportError):
    """An optional dependency a command needs is missing; the message names the extra."""

    exit_code: ClassVar[int] = 2  # install it and run again

    def __init__(self, package: str, extra: str, purpose: str) -> None:
        self.package = package
        self.extra = extra
        super().__init__(f"{purpose} needs the '{package}' package: "
                         f"pip install 'wavego[{extra}]' (or pip install {package})")
