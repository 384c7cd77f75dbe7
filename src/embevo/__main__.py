"""`python -m embevo` is the `embevo` command."""

from embevo.cli import main

main()
