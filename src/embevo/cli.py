"""The `embevo` command: a thin layer over the library."""

from __future__ import annotations

import typer

from embevo import __version__

app = typer.Typer(
    help="Embodied evolution of RAM-network robot controllers (do Valle Simoes, 2008).",
    no_args_is_help=True,
    add_completion=False,
)


@app.command()
def version() -> None:
    """Print embevo's version."""
    typer.echo(__version__)


def main() -> None:
    """Console-script entry point."""
    app()
