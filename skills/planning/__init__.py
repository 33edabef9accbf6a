"""Motion generation: jerk-limited trajectories (ruckig) and the human-like fPCA planner."""
