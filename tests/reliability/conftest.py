"""The standing reliability suite: reduced sizes in ``make test`` (CI), full sizes with
``LIGHTAMP_RELIABILITY=full`` (``make soak``, ``make fuzz``)."""

import os

import pytest

FULL = os.environ.get("LIGHTAMP_RELIABILITY", "").lower() == "full"


def size(ci: int, full: int) -> int:
    """The size of a run: ``ci`` in the default test run, ``full`` under make soak/fuzz."""
    return full if FULL else ci


@pytest.fixture(scope="session")
def full_size() -> bool:
    return FULL
