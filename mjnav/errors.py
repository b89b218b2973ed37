"""mjnav's exceptions. Each message names the file or field at fault and the fix."""

from __future__ import annotations


class MjnavError(Exception):
    """Base class of every error mjnav raises on purpose."""


class MeshImportError(MjnavError, ValueError):
    """A mesh file that cannot be used: missing, unreadable, empty, degenerate."""


class DecompositionError(MjnavError, RuntimeError):
    """CoACD failed, crashed or timed out on one mesh."""


class BundleError(MjnavError, ValueError):
    """A scene bundle that is missing, corrupt, or would overwrite an existing one."""


class ConfigError(MjnavError, ValueError):
    """A configuration value out of its allowed range."""
