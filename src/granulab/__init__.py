"""granulab: a virtual soil-mechanics laboratory built on a Discrete Element Method engine."""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("granulab")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"

from .errors import GranulabError, RunInterrupted, SimulationError, SpecError  # noqa: E402

__all__ = ["__version__", "GranulabError", "RunInterrupted", "SimulationError", "SpecError"]

# what users handle, imported when first asked for (granulab.Results, granulab.RunSpec, ...)
_LAZY = {"Results": ".io.results", "RunSpec": ".config", "PreparationSpec": ".config", "CampaignSpec": ".config",
         "TestSpec": ".config"}


def __getattr__(name):
    if name in _LAZY:
        from importlib import import_module

        return getattr(import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def run(spec, folder=None, progress=None, **options):
    """Run a compression test from a spec (path, dict or RunSpec); see :func:`granulab.api.run`."""
    from .api import run as _run

    return _run(spec, folder=folder, progress=progress, **options)


def resume(folder, progress=None, **options):
    """Continue an interrupted run from its checkpoint; see :func:`granulab.api.resume`."""
    from .api import resume as _resume

    return _resume(folder, progress=progress, **options)


def report(folder, fields=False):
    """Re-make summary and plots of a results folder; see :func:`granulab.api.report`."""
    from .api import report as _report

    return _report(folder, fields=fields)


__all__ += ["run", "resume", "report", *_LAZY]
