"""The command line, `vlcpose <command>`: the parser in `commands`, each command in a module."""

from .commands import main

__all__ = ["main"]
