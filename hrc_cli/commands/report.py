"""Placeholder until the owning issue lands its command(s)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Register nothing yet."""
