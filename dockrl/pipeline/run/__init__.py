"""The declarative pipeline runner (:mod:`.runner`) and the built-in stage
kinds it runs (:mod:`.kinds`)."""
