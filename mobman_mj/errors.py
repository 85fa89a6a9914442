"""Typed exceptions. Each message names the bad quantity and, where there is a
finite set, the valid choices."""

from __future__ import annotations

from collections.abc import Iterable


def short_repr(value: object, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters: a value read from a file can be a megabyte long."""
    try:
        text = repr(value)
    except ValueError:  # an integer with more digits than Python prints
        text = f"<an integer of about {value.bit_length() * 0.30103:.0f} digits>"  # type: ignore[attr-defined]
    return text if len(text) <= limit else text[: limit - 3] + "..."


class MobmanError(Exception):
    """Base class of every error this package raises on purpose."""


class ScenarioError(MobmanError, ValueError):
    """A scenario file or table is malformed; ``field`` is the dotted path of the bad entry (``reference.sin_amp``),
    ``source`` the file (``scenario.py`` validates; the faults and the runner name their keys with it too)."""

    def __init__(self, field: str, message: str, source: str = ""):
        self.field, self.source = field, source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field}: {message}")


class ModelFileError(MobmanError):
    """An MJCF file is missing, unreadable or malformed."""


class UnknownNameError(MobmanError, KeyError):
    """A body, joint, geom, actuator, controller or scenario name does not exist."""

    def __init__(self, kind: str, name: str, valid: Iterable[str]):
        self.kind, self.name, self.valid = kind, name, sorted(valid)
        super().__init__(f"unknown {kind} {name!r}; valid {kind} names: {', '.join(self.valid) or '(none)'}")

    def __str__(self) -> str:  # KeyError would print the repr of the message
        return self.args[0]


class InvalidParameterError(MobmanError, ValueError):
    """A parameter is out of its valid range or of the wrong type."""

    def __init__(self, name: str, value: object, requirement: str):
        self.name, self.value, self.requirement = name, value, requirement
        super().__init__(f"{name} = {short_repr(value)}: {requirement}")


class SingularConfigurationError(MobmanError, ArithmeticError):
    """The reduction is undefined at this state (a guard of seed-notes E10, or J^1 loses rank)."""

    def __init__(self, quantity: str, value: float, limit: float, why: str):
        self.quantity, self.value, self.limit = quantity, value, limit
        super().__init__(f"{quantity} = {value:.6g} beyond the limit {limit:.6g}: {why}")


class ConstraintViolationError(MobmanError, ArithmeticError):
    """A state is off the constraint manifold by more than the tolerance."""

    def __init__(self, quantity: str, value: float, tolerance: float):
        self.quantity, self.value, self.tolerance = quantity, value, tolerance
        super().__init__(
            f"{quantity} = {value:.6g} exceeds the tolerance {tolerance:.6g}: the state is off the constraint"
        )


class ControllerLoadError(MobmanError):
    """A controller named by a module or file path cannot be loaded, or is not a law."""

    def __init__(self, spec: str, why: str):
        self.spec = spec
        super().__init__(f"controller {spec}: {why}")


class RobotDataMissingError(MobmanError):
    """A robot's model comes from a package that is not installed (``pip install 'mobman-mj[robots]'``)."""

    def __init__(self, robot: str, package: str, why: str):
        self.robot, self.package = robot, package
        super().__init__(
            f"robot {robot!r} is built from the {package!r} package, which {why}; "
            f"install it with: pip install 'mobman-mj[robots]'"
        )


class OutputFolderError(MobmanError, OSError):
    """An output folder cannot be used: not a folder, not writable, or in use by another run."""

    def __init__(self, path: object, why: str):
        self.path, self.why = str(path), why
        super().__init__(f"output folder {self.path!r}: {why}")

    def __str__(self) -> str:  # OSError would print its own (errno, strerror) form
        return self.args[0]


class EngineMismatchError(MobmanError):
    """Numbers written under one physics engine or nominal-model library (MuJoCo, Pinocchio) compared with a run
    under another version: a run's bits follow those compiled libraries, so the comparison would measure the
    engine, not the code."""

    def __init__(self, what: str, recorded: dict[str, str], here: dict[str, str], remedy: str):
        self.recorded, self.here = dict(recorded), dict(here)
        differ = [k for k in here if recorded.get(k) != here[k]]
        was = ", ".join(f"{k} {recorded.get(k) or '(not recorded)'}" for k in differ)
        now = ", ".join(f"{k} {here[k]}" for k in differ)
        super().__init__(
            f"{what} was written under {was}, and this machine runs {now}; a run's bits follow the physics engine "
            f"and the nominal model's library, so the numbers cannot be compared: {remedy}"
        )


class UserLawError(MobmanError):
    """A user's law (one not built in) failed in one of its hooks: it raised (``SystemExit`` included), or ``law``
    returned something other than ``(L^T u_a (nz,), u_b)``. ``where`` is ``file:line``, the innermost frame of the
    traceback in the law's own file (else the hook's definition); ``hook`` is ``Class.method`` (``__init__``,
    ``law``, ``reset``, ``Gains``); ``what`` the exception as ``Type: message``. The original exception is the
    ``__cause__`` (its traceback is what ``--debug`` prints). A run ends on it as aborted (exit 1), never as the
    project's bug (exit 3)."""

    def __init__(self, where: str, hook: str, what: str):
        self.where, self.hook, self.what = where, hook, what
        super().__init__(f"law {where} ({hook}): {what}")


class LawOutputError(MobmanError, TypeError):
    """A law's ``law`` (of the law named ``law``) returned something ``Controller.compute`` cannot use; the message
    says what it returned and what it must be (``UserLawError`` adds the law's file and line)."""

    def __init__(self, law: str, got: object, requirement: str):
        self.law, self.got = law, got
        super().__init__(f"returned {short_repr(got)}: {requirement}")


class LoopStateError(MobmanError, RuntimeError):
    """A stepped closed loop (``stepper.ClosedLoop``) was asked for something its state does not allow: a step
    before ``reset`` or after the run ended, a ``reset`` while a run is going on. ``state`` is where it stood."""

    def __init__(self, action: str, state: str, remedy: str):
        self.action, self.state = action, state
        super().__init__(f"{action}: the loop is {state}; {remedy}")
