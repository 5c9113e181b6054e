"""``python -m tenscli`` runs the command line."""

from tenscli.cli import main

main()
