"""The errors granulab raises on purpose.

Bad input of any kind (a spec value, a packing file, a time step) is a :class:`SpecError` whose
message names the key, the value and what is allowed. A simulation that goes wrong while running is
a :class:`SimulationError`.
"""


class GranulabError(Exception):
    """Base class of the errors granulab raises on purpose."""


class SpecError(GranulabError, ValueError):
    """Invalid input: the message names the key, the offending value and what is allowed."""

    def __init__(self, key: str, value, allowed: str, where: str | None = None):
        self.key = key
        self.value = value
        self.allowed = allowed
        self.where = where
        prefix = f"{where}: " if where else ""
        super().__init__(f"{prefix}{key} = {value!r} is invalid: {allowed}")

    def __reduce__(self):
        # rebuilt from its fields, so that it crosses process boundaries (process pools, Dask)
        return type(self), (self.key, self.value, self.allowed, self.where)


class SimulationError(GranulabError, RuntimeError):
    """A run that cannot go on (unstable, NaN, particles escaping); the message says what happened.
    ``step``: the step it happened at (str() then starts "step N: "), None where the message says
    it or no step applies."""

    def __init__(self, message: str, step: int | None = None):
        super().__init__(message if step is None else f"step {step}: {message}")
        self.message, self.step = message, step

    def __reduce__(self):  # (rebuilt from its fields across process boundaries, as SpecError)
        return type(self), (self.message, self.step)


class RunInterrupted(Exception):
    """A run stopped by a signal (``handle_signals``) or a stop request: str() is the message
    logged, ``resume_command`` the shell command that goes on (None when there is no checkpoint)."""

    def __init__(self, message: str, resume_command: str | None = None):
        super().__init__(message)
        self.resume_command = resume_command
