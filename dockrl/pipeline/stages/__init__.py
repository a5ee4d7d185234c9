"""One module per pipeline stage: teleop, ingest, discretize (and the spec
binding it shares with coverage and augment), augment, coverage, train, evaluate."""
