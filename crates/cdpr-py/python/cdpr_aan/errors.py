"""The exceptions of cdpr_aan: each carries the same one-line message as the CLI."""


class Error(Exception):
    """Base of every cdpr_aan error."""


class ConfigError(Error, ValueError):
    """A value or combination that cannot work (a scenario key, an array shape, a method)."""


class FileError(Error, OSError):
    """A file that cannot be read or parsed, or a scenario name that is neither built in nor a file."""


class SimulationError(Error, RuntimeError):
    """A run that failed midway (an unsupervised controller's error, a diverged plant).

    ``run`` is the partial ``Run`` (its cycles so far) when the error is a run's; a batch's
    error also carries ``runs``, the batch's results in input order (``Run`` or this error
    for each failed one)."""

    run = None
    runs = None
