"""Robot files (YAML) of the shipped robots; parsed by ``drivers.robot_file``."""
