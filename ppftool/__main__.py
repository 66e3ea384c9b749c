"""``python -m ppftool`` runs the command line."""

from ppftool.cli import main

main()
