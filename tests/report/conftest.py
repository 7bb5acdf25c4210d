"""Fixtures shared by the report's tests."""

from __future__ import annotations

import pytest

from pegexplore.workbook.session import Workbook


@pytest.fixture(scope="module")
def wb(tmp_path_factory: pytest.TempPathFactory) -> Workbook:
    """A smoke-profile workbook in a temporary root (only its profile's name is read)."""
    return Workbook.open("smoke", root=tmp_path_factory.mktemp("later"))
