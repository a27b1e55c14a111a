"""Test order: the tests marked slow first.

``make unit`` hands whole modules to its workers (``--dist loadscope``) in
collection order (``--no-loadscope-reorder``); with the long grading modules
first, the short ones fill the end and neither worker waits for the other.
"""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # a stable sort: the order within stays
