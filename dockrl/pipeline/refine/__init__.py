"""The incremental refinement loop: the loop itself (:mod:`.loop`), failure
regions and targeted starts, the data it appends, its report, and the
simulator-driven run (:mod:`.sim`). Imports the stages, never the runner."""
