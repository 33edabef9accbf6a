"""``ambidex.kernel_sources``: the cache key of kernels that call kernels of other files."""

from __future__ import annotations

import hashlib
import sys
import types
from pathlib import Path

import pytest

from ambidex import kernel_sources, plain
from ambidex.kernel_sources import sources_hash


def test_the_hash_is_of_the_files_in_order_and_changes_with_either() -> None:
    both = hashlib.sha256(
        Path(kernel_sources.__file__).read_bytes() + Path(plain.__file__).read_bytes()
    ).hexdigest()
    assert sources_hash(kernel_sources, plain) == both
    assert sources_hash(plain, kernel_sources) != both
    assert sources_hash(plain) != sources_hash(kernel_sources)


def test_a_module_without_a_source_file_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="module sys has no source file"):
        sources_hash(sys)
    with pytest.raises(ValueError, match="fresh"):
        sources_hash(types.ModuleType("fresh"))
