"""Moving leaves: move to a pose or joints, visual servoing, align, squeeze, hold, move, release."""
