"""Drivers: the boundary to the world (interfaces, MuJoCo simulation, zenoh remote, replay)."""
