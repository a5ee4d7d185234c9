"""``python -m dockrl`` is the ``dockrl`` command."""

from dockrl.cli import main

main()
