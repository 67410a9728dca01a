"""``python -m penwalk``: the same as the ``penwalk`` command."""

from .cli.main import command

raise SystemExit(command())
