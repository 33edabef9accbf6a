"""Perception leaves: localise the box from tags, estimate it from a depth cloud, rank grasps."""
