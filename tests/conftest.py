"""Suite-wide collection order: the longest module first.

The suite runs on every core (``-n auto --dist loadgroup`` in ``pyproject.toml``).
``tests/test_consistency.py`` shares one 30-seed Monte Carlo between its tests, so it is
an ``xdist_group`` that a single worker runs; started first, it overlaps the rest of the
suite instead of trailing it.
"""

import pytest

FIRST = "test_consistency.py"


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: item.path.name != FIRST)
