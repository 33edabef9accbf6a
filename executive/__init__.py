"""Executive: YAML loading and validation, tick loop, event bus, recorder, views and CLI."""
