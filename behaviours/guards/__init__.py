"""Guards that run beside the active skill and fail fast: slip, crush, joint-limit / workspace."""
