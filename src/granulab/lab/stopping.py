"""Stopping a run cleanly: signals turned into a request checked between pieces of steps, where
an interrupt came from, and what the summary and the message then say."""

from __future__ import annotations

import signal
from pathlib import Path


class SignalCatcher:
    """A context in which SIGINT and SIGTERM call ``self._handle(signum, frame)`` (with
    ``install``; without, the caller's handlers are left as they are); the caller's handlers are
    put back at the end. Outside the main thread (a Dask worker) the signals are left alone."""

    def __init__(self, install: bool = True):
        self.install = install
        self.previous = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM) if self.install else ():
            try:
                self.previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave the signals alone
                pass
        return self

    def _handle(self, signum, frame):
        raise NotImplementedError

    def __exit__(self, *exc):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        return False


class StopRequest(SignalCatcher):
    """Why a run should stop at the end of its current piece of steps, if it should.

    With ``install``, SIGINT / SIGTERM set the flag instead of raising in the middle of a step
    (a second one raises KeyboardInterrupt at once); without, the caller's handlers are left as
    they are. ``stop_when()`` returning True sets it too (checked by :meth:`requested`)."""

    def __init__(self, install: bool = True, stop_when=None):
        super().__init__(install)
        self.stop_when = stop_when
        self.signal = None

    def _handle(self, signum, frame):
        if self.signal is not None:  # a second Ctrl-C: stop at once
            raise KeyboardInterrupt
        self.signal = signal.Signals(signum).name

    def requested(self) -> bool:
        if self.signal is None and self.stop_when is not None and self.stop_when():
            self.signal = "a stop request"
        return self.signal is not None


def between_pieces(tb, callbacks) -> bool:
    """Whether an exception with traceback ``tb`` came while run_test was in one of the
    ``callbacks`` it calls between two pieces of steps (they read the simulation, never change
    it): then the state is the consistent one at the end of a piece, and a checkpoint of it
    resumes exactly. Anywhere else (inside the steps) it may be half-way through a step."""
    from .compression import run_test

    codes = {getattr(fn, "__code__", None) for fn in callbacks} - {None}
    while tb is not None:
        if tb.tb_frame.f_code is run_test.__code__:
            return tb.tb_next is not None and tb.tb_next.tb_frame.f_code in codes
        tb = tb.tb_next
    return False


def trim_history(history: dict) -> None:
    """Cut the history's columns to the same length (a row may be half-recorded when a run is
    interrupted in the middle of a step)."""
    rows = min((len(v) for v in history.values()), default=0)
    for column in history.values():
        del column[rows:]


def interrupted_status(who: str, out: Path, checkpoint_step: int | None, resume_command: str | None) -> tuple[str, str]:
    """The summary status and the message of an interrupted run. ``checkpoint_step``: the step
    of the checkpoint kept when the interrupt came in the middle of a step (None: a checkpoint
    of the last state was written); ``resume_command``: None when nothing can be resumed."""
    if resume_command is None:
        return (f"interrupted by {who} in the middle of a step, before the first checkpoint: nothing to resume, "
                f"run it again", f"interrupted by {who} in the middle of a step, before the first checkpoint: the "
                                 f"history so far is in {out}; nothing to resume: run it again")
    if checkpoint_step is not None:
        return (f"interrupted by {who} in the middle of a step; resume from the checkpoint at step {checkpoint_step} "
                f"with: {resume_command}", f"interrupted by {who} in the middle of a step: the history so far and "
                f"the checkpoint at step {checkpoint_step} are in {out}; resume with: {resume_command}")
    return (f"interrupted by {who}; resume with: {resume_command}",
            f"interrupted by {who}: history and checkpoint are in {out}; resume with: {resume_command}")
