"""Behaviours: py_trees leaves and decorators, thin adapters between the blackboard and skills.

Importing this package registers every built-in node type (see ``behaviours.registry``).
"""
