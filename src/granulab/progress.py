"""Progress of a run's long phases (preparation, seating of a flexible boundary, field output) on
stderr, as tqdm bars.

The phases run deep inside the library (a boundary seats itself while the test is set up), so the
run driver does not pass a callback down through every call: it switches the bars on for the
current context with ``showing_progress(True)``, and a phase opens its bar with ``phase(...)``,
which is a bar that does nothing where progress is off (the default: the Python API, campaigns,
tests, output to a file).
"""

from __future__ import annotations

import contextlib
import contextvars
import sys

_ENABLED = contextvars.ContextVar("granulab_progress", default=False)


@contextlib.contextmanager
def showing_progress(enabled: bool):
    """Within this block, phases show their bars (when ``enabled``)."""
    token = _ENABLED.set(bool(enabled))
    try:
        yield
    finally:
        _ENABLED.reset(token)


def progress_shown() -> bool:
    """Whether phases show bars in the current context."""
    return _ENABLED.get()


class PhaseBar:
    """One phase's bar: ``update(done, **postfix)`` sets how much of ``total`` is done (tqdm gives
    the elapsed time and the time left) and what to show after it; ``close()`` ends the line."""

    def __init__(self, description: str, total: float | None, unit: str, enabled: bool | None = None,
                 bar_format: str = "{desc}: {percentage:3.0f}%|{bar}| {n:g}/{total:g} {unit} "
                                   "[{elapsed}<{remaining}{postfix}]"):
        self.bar = None
        if progress_shown() if enabled is None else enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=description, unit=unit, file=sys.stderr, mininterval=0.5,
                            dynamic_ncols=True, leave=True, bar_format=bar_format)

    def update(self, done: float, text: str | None = None, **fields) -> None:
        """``done`` of the total; after the bar ``text``, or the ``fields`` as "name value"."""
        if self.bar is None:
            return
        try:
            self.bar.n = min(done, self.bar.total) if self.bar.total else done
            if text is None and fields:
                text = ", ".join(f"{k.replace('_per_', '/')} {v}" for k, v in fields.items())
            if text is not None:
                self.bar.set_postfix_str(text, refresh=False)
            self.bar.refresh()
        except OSError:  # the terminal or pipe went away (e.g. `| head`): the work goes on without the bar
            self.bar = None

    def set_description(self, description: str) -> None:
        """Name the phase's current stage."""
        if self.bar is not None and self.bar.desc != description:
            self.bar.set_description_str(description, refresh=False)

    def close(self) -> None:
        try:
            if self.bar is not None:
                self.bar.close()
        except OSError:
            pass
        self.bar = None


@contextlib.contextmanager
def phase(description: str, total: float | None = None, unit: str = "it"):
    """A bar for one phase (nothing where progress is off), closed when the block ends."""
    bar = PhaseBar(description, total, unit)
    try:
        yield bar
    finally:
        bar.close()


def engine_compiled() -> bool:
    """Whether numba's cache holds the compiled step kernel (false on a machine's first run, which
    compiles the engine: a minute or two), judged from its cache index files."""
    import os
    from pathlib import Path

    from .engine.kernels import step

    source = Path(step.__file__).resolve()
    places = [source.parent / "__pycache__"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        places.append(Path(os.environ["NUMBA_CACHE_DIR"]))
    return any(any(place.rglob(f"{source.stem}.*.nbi")) for place in places if place.is_dir())
