"""Click commands, one module per ``dockrl <stage>``; loaded lazily by dockrl.cli."""
