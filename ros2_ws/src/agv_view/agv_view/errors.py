"""Exceptions of the view package."""

from __future__ import annotations

__all__ = ['ViewError']


class ViewError(Exception):
    """A view input the core cannot turn into a message (a bad image layout, a bad course)."""
