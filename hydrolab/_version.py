"""The package version, importable from every layer (imports nothing)."""

__version__ = "0.1.0"
