"""The distribution's version: one for its four packages, pyproject.toml's, as installed."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("midair-fatigue")
except PackageNotFoundError:  # a source tree on sys.path that was never installed
    __version__ = "0+unknown"
