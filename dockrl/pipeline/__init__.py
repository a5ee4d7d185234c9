"""The product's pipeline, in three layers (each imports only those before it):

- :mod:`dockrl.pipeline.stages` — one module per stage (teleop, ingest,
  discretize, augment, coverage, train, evaluate): library functions that turn
  dataset revisions into new ones;
- :mod:`dockrl.pipeline.refine.loop` — the incremental refinement loop and its data,
  failure regions, report and simulated driver;
- :mod:`dockrl.pipeline.run` — the declarative runner (``dockrl run``) and the
  built-in stage kinds it dispatches to.

The paper's experiments live above, in :mod:`dockrl.experiments`; the CLI
above both, in :mod:`dockrl.commands`.
"""
