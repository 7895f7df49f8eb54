"""The ``quadtrack`` command: one subcommand per module (:mod:`.main` run/reproduce/
validate/gains, :mod:`.batch`, :mod:`.study` variants/compare)."""

from .main import build_parser, console, main

__all__ = ["build_parser", "console", "main"]
