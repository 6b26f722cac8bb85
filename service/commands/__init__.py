"""Subcommands of the ``corridor`` CLI; each module defines ``register(subparsers)``."""
