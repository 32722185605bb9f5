"""Clearcoat: server-side paint appearance rendering streamed to a browser."""

__version__ = "0.1.0"
