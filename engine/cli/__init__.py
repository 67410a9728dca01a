"""The ``penwalk`` command: one thin module per verb (``penwalk.cli.<verb>``)."""
