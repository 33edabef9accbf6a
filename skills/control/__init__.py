"""Controllers that run on an arm's servo loop: task-space DLS, squeeze, hybrid force/impedance."""
