"""The stages as transformations between dataset revisions, the refinement
loop, and the runner."""
