"""Subcommands of the ``harvest-arm`` CLI, one module per topic (see :mod:`planning.cli`)."""
