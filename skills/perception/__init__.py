"""Perception skills: fiducial box localisation, point-cloud box estimation, grasp-point ranking."""
