"""The project's exceptions: one base class, so callers (the CLI) can catch every user-facing error."""

from __future__ import annotations

__all__ = ["QuadcrawlError", "ConfigError", "ScenarioError", "UnsupportedFeatureError"]


class QuadcrawlError(Exception):
    """Base class of every error quadcrawl raises on purpose (bad input, unsupported request)."""


class ConfigError(QuadcrawlError):
    """A controller or sensor parameter has a wrong name, type or value."""


class ScenarioError(QuadcrawlError):
    """A scenario file or name is malformed, unknown or holds an impossible value."""


class UnsupportedFeatureError(QuadcrawlError):
    """The request is valid but asks for something this version does not simulate yet."""
