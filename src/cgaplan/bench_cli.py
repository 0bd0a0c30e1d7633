"""Command registration (filled in by its own module's work)."""

from __future__ import annotations


def register(app) -> None:
    return None
