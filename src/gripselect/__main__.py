"""``python -m gripselect``: the same as the ``gripselect`` command."""

from .cli import main

main()
