"""Built-in node types: composites, decorators and generic leaves (wait, events, log...)."""
