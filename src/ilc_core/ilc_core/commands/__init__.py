"""Subcommands of `ilc`, one module each (see ilc_core.cli)."""
