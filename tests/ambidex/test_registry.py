"""The lazily loaded factory registry behind scenes and timeline sections."""

from __future__ import annotations

import pytest

from ambidex.errors import ConfigError
from ambidex.registry import Registry


def test_a_name_registered_twice_is_a_configuration_error() -> None:
    reg: Registry[object] = Registry("scene", ())
    reg.register("a")(lambda: 1)
    with pytest.raises(ConfigError, match="scene 'a' is registered twice"):
        reg.register("a")(lambda: 2)


def test_providers_load_on_first_lookup_and_a_missing_provider_package_is_skipped() -> None:
    reg: Registry[object] = Registry("scene", ("no_such_package_for_ambidex.scenes",))
    assert reg.names() == []
    assert reg.find("x") is None


def test_a_provider_that_fails_inside_is_not_hidden() -> None:
    # the provider exists but imports a module that does not: that is a bug, not "not installed"
    reg: Registry[object] = Registry("scene", ("tests.ambidex.broken_provider",))
    with pytest.raises(ModuleNotFoundError, match="module_that_does_not_exist"):
        reg.names()
