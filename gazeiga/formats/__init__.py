"""Every file format gazeiga reads or writes, each with its round-trip test: scene TOML, genome JSON,
BVH, gaze curves CSV, ballot CSV."""
