"""Exception types. Each subclasses a built-in so callers can catch it either way."""

from __future__ import annotations

from dataclasses import dataclass


class OscBudgetError(Exception):
    """Base of every error oscbudget raises on purpose."""


@dataclass(frozen=True)
class Problem:
    """One problem in a profile: where it is and what was expected."""

    path: str
    line: int | None
    message: str

    def __str__(self) -> str:
        where = f" (line {self.line})" if self.line else ""
        return f"{self.path}{where}: {self.message}"


class ProfileError(OscBudgetError, ValueError):
    """A mission profile (or a file it names, or a limits file) is invalid.

    Parameters
    ----------
    problems : list of Problem
        Every problem found, each with its key path, its line and what was expected.
    source : str
        The file, for the message.
    """

    def __init__(self, problems: list[Problem], source: str = "") -> None:
        self.problems = list(problems)
        self.source = source
        head = f"{source}: " if source else ""
        super().__init__(head + "; ".join(str(p) for p in self.problems))


class RunError(OscBudgetError, ValueError):
    """A run cannot be made as asked: arguments that contradict each other, or a scheduler
    that cannot be reached."""


class NumericalError(OscBudgetError, ArithmeticError):
    """A sample produced a NaN or inf; the run stops rather than report it."""


class ResultsError(OscBudgetError, OSError):
    """A results folder is missing, incomplete or from another run."""


class WorkerLost(OscBudgetError, RuntimeError):
    """A worker process or cluster worker died under a chunk (killed, out of memory); the
    chunks finished before it are kept for a resume."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP (what `timeout`, CI runners and schedulers send, and a closed
    terminal): handled as Ctrl-C is, with the signal's own exit status, 128 + signum."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
