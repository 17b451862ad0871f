"""granulab: a virtual soil-mechanics laboratory built on a Discrete Element Method engine."""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("granulab")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"

from .errors import GranulabError, SimulationError, SpecError  # noqa: E402

__all__ = ["__version__", "GranulabError", "SimulationError", "SpecError"]
