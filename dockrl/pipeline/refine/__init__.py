"""The incremental refinement loop: the loop itself (:mod:`.loop`), failure
regions, the arms' strategies (take-over, failed starts, random), the
measurements (held-out starts, paired differences), the data it appends,
human requests, its report, and the
simulator-driven run (:mod:`.sim`). Imports the stages, never the runner."""
