"""Settings validation and schedules."""

import dataclasses

import pytest

from sipcc_drake.errors import InputError
from sipcc_drake.sipcc import (
    ComplementaritySchedule,
    ExchangeSettings,
    LineSearchSettings,
    MpccSettings,
    SipccSettings,
    TerminationSettings,
)


def test_defaults_are_the_papers():
    """The defaults carry the paper's values where it gives them."""
    s = SipccSettings()
    assert s.termination.complementarity_gap_tolerance == 1e-2
    assert s.termination.balance_tolerance == 1e-2
    assert s.termination.penetration_tolerance == 1e-3
    assert s.line_search.shrink == 0.8
    assert s.line_search.penetration_limit == -1e-3
    assert s.mpcc.solver == "snopt" and s.mpcc.major_step_limit == 0.02
    assert s.mpcc.major_iterations_initial == 5 and s.mpcc.major_iterations_max == 50


def test_tau_schedule_decays_to_its_floor():
    """tau_k = max(0.01 * 0.2^k, 1e-7)."""
    c = ComplementaritySchedule()
    assert c.tau(0) == pytest.approx(1e-2)
    assert c.tau(2) == pytest.approx(4e-4)
    assert c.tau(30) == 1e-7


def test_major_iterations_grow_and_cap():
    """The major-iteration limit starts at 5, grows per outer iteration and stops at 50."""
    m = MpccSettings()
    assert m.major_iterations(0) == 5
    assert m.major_iterations(1) == 5 + m.major_iterations_growth
    assert m.major_iterations(1000) == 50


def test_settings_are_frozen():
    """Settings cannot be changed in place."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        SipccSettings().termination.max_outer_iterations = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    "factory, field",
    [
        (lambda: MpccSettings(solver="knitro"), "MpccSettings.solver"),
        (lambda: TerminationSettings(max_outer_iterations=0), "max_outer_iterations"),
        (lambda: LineSearchSettings(shrink=1.5), "shrink"),
        (lambda: ExchangeSettings(max_new_points=0), "max_new_points"),
        (lambda: ComplementaritySchedule(rate=0.0), "rate"),
    ],
)
def test_bad_values_raise_input_error_naming_the_field(factory, field):
    """A bad setting raises InputError whose message names the field."""
    with pytest.raises(InputError, match=field):
        factory()
