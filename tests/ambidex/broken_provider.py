"""A provider module whose own import fails (used by test_registry)."""

import module_that_does_not_exist  # noqa: F401
