"""CLI subcommands, one module each (see mario_fg.cli)."""
