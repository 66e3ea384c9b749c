"""``ppftool import frf|records|plant``: a measured FRF, two recorded channels or a plant from
another tool's file, written as a stage file the pipeline takes as it takes its own."""

import typer

app = typer.Typer(
    help="Bring a measured FRF, recorded time series or a plant from another tool into a stage "
    "file.",
    no_args_is_help=True,
    rich_markup_mode=None,
)
"""The ``import`` command group."""
