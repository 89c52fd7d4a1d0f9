"""Error types that the command line turns into clear messages and exit codes.

``ModelError`` (exit code 2) is bad input: it names the file, the line and the field.
``SolverError`` (exit code 1) is a failure at run time: it names the time and the state.
"""


class RattleError(Exception):
    """Base class of every error rattle reports without a traceback."""

    exit_code = 1


class ModelError(RattleError):
    """Bad input in a model file, a study file or a command-line override."""

    exit_code = 2

    def __init__(self, message, file=None, line=None, field=None):
        self.message = message
        self.file = file
        self.line = line
        self.field = field
        super().__init__(self.format())

    def where(self):
        """``"FILE:LINE: "``, ``"FILE: "`` or ''."""
        if self.file is None:
            return ""
        return f"{self.file}:{self.line}: " if self.line is not None else f"{self.file}: "

    def format(self):
        field = f"{self.field}: " if self.field else ""
        return f"{self.where()}{field}{self.message}"


class ImplausibleValue(ModelError):
    """A value inside the hard bounds but outside the range where real drivelines live
    (:mod:`rattle.core.plausible`): a warning, an error (exit 2) under ``--strict``. Its
    message names the parameter (``mesh.backlash = 0.1 m ...``), so ``format`` leaves the
    field out."""

    def format(self):
        return f"{self.where()}{self.message} (--strict)"

    def warning(self):
        """The warning line: ``FILE:LINE: warning: MESSAGE``."""
        return f"{self.where()}warning: {self.message}"


class ModelErrors(ModelError):
    """Several input errors found in one pass; each is reported."""

    def __init__(self, errors):
        self.errors = list(errors)
        RattleError.__init__(self, "\n".join(e.format() for e in self.errors))
        self.message = str(self)
        self.file = self.errors[0].file if self.errors else None
        self.line = self.errors[0].line if self.errors else None
        self.field = None

    def format(self):
        return "\n".join(e.format() for e in self.errors)


class SolverError(RattleError):
    """The integration failed (step size underflow, non-finite state)."""

    exit_code = 1

    def __init__(self, message, time=None, state=None):
        self.time = time
        self.state = state
        super().__init__(message)


class Interrupted(KeyboardInterrupt):
    """A command stopped by a signal: ``signum`` is SIGINT (Ctrl-C) or SIGTERM (kill); the
    exit code is 128 + signum (130, 143). A KeyboardInterrupt, so that every place that
    keeps its work on Ctrl-C (a run's samples, a study's finished runs) keeps it here too."""

    def __init__(self, signum=None):
        import signal

        self.signum = int(signal.SIGINT if signum is None else signum)
        super().__init__(signal.Signals(self.signum).name)
