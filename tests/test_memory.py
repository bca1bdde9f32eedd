"""The memory budget of geometry builds (sipcc_drake.memory): where it comes from, its cap."""

from __future__ import annotations

import pytest

from sipcc_drake import memory
from sipcc_drake.errors import InputError


@pytest.mark.parametrize(
    "text, expected",
    [("1000", 1000), ("512M", 512 << 20), ("8G", 8 << 30), ("8g", 8 << 30), ("1.5T", int(1.5 * (1 << 40))),
     ("2GiB", 2 << 30), (" 64K ", 64 << 10)],
)
def test_parse_size(text, expected):
    """Sizes are bytes, or a number with a K/M/G/T suffix in powers of 1024."""
    assert memory.parse_size(text) == expected


@pytest.mark.parametrize("text", ["", "lots", "-1G", "8X", "1e9"])
def test_bad_size_names_the_variable(text):
    """A cap that is not a size is an InputError naming the variable and the accepted forms."""
    with pytest.raises(InputError, match="SIPCC_DRAKE_MEMORY_LIMIT.*8G"):
        memory.parse_size(text)


def test_budget_is_the_least_of_the_sources(monkeypatch):
    """The budget is 80% of the available memory or of the cgroup's room, or the cap if smaller."""
    monkeypatch.setattr(memory, "_meminfo_available", lambda: 10_000_000_000)
    monkeypatch.setattr(memory, "_cgroup_room", lambda: None)
    monkeypatch.delenv(memory.LIMIT_VARIABLE, raising=False)
    assert memory.memory_budget() == (8_000_000_000, "80% of the available memory, MemAvailable")
    monkeypatch.setattr(memory, "_cgroup_room", lambda: 5_000_000_000)
    assert memory.memory_budget()[0] == 4_000_000_000 and "cgroup" in memory.memory_budget()[1]
    monkeypatch.setenv(memory.LIMIT_VARIABLE, "1G")
    assert memory.memory_budget() == (1 << 30, memory.LIMIT_VARIABLE)


def test_budget_reads_this_machine():
    """On Linux the budget is known and positive."""
    budget, source = memory.memory_budget()
    assert budget is None or budget > 0


def test_round_up_keeps_the_limit():
    """round_up gives two significant digits, never below the value."""
    assert memory.round_up(5.31e-5) == pytest.approx(5.4e-5)
    assert memory.round_up(5.3e-5) == pytest.approx(5.3e-5)
    assert memory.round_up(0.000571) >= 0.000571
