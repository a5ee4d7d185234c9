"""Click commands, one module per ``dockrl <stage>``; loaded lazily by dockrl.cli.

The command layer sits above :mod:`dockrl.pipeline` and :mod:`dockrl.experiments`
(``demo`` and ``reproduce`` run experiments), so it is a top-level package."""
