"""Settings validation and schedules."""

import dataclasses

import pytest

from sipcc_drake.errors import InputError
from sipcc_drake.sipcc import (
    ComplementaritySchedule,
    ElasticComplementaritySettings,
    ExchangeSettings,
    ForcePolishSettings,
    ForceSupportSettings,
    FullStepQueueSettings,
    GuardSettings,
    LineSearchSettings,
    MeritWeights,
    MpccSettings,
    SipccSettings,
    TerminationSettings,
    loop_parts,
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
        (lambda: ExchangeSettings(min_index_separation=-1.0), "min_index_separation"),
        (lambda: MeritWeights(conic=-1.0), "MeritWeights.conic"),
        (lambda: MpccSettings(aggregate_elastic_weight=0.0), "aggregate_elastic_weight"),
        (lambda: ElasticComplementaritySettings(initial=10.0, maximum=1.0), "maximum"),
        (lambda: ElasticComplementaritySettings(growth=0.5), "growth"),
        (lambda: FullStepQueueSettings(max_per_group=0), "max_per_group"),
        (lambda: ForceSupportSettings(distance=-1.0), "ForceSupportSettings.distance"),
        (lambda: GuardSettings(separation=-1.0), "GuardSettings.separation"),
        (lambda: ForcePolishSettings(gap_weight=-1.0), "gap_weight"),
        (lambda: ComplementaritySchedule(rate=0.0), "rate"),
    ],
)
def test_bad_values_raise_input_error_naming_the_field(factory, field):
    """A bad setting raises InputError whose message names the field."""
    with pytest.raises(InputError, match=field):
        factory()


def test_the_default_settings_enable_no_departure():
    """SipccSettings() is the paper's algorithm: no part of the loop is on."""
    assert loop_parts(SipccSettings()) == []


def test_each_part_is_switched_on_by_its_own_settings():
    settings = SipccSettings(
        guards=GuardSettings(enabled=True),
        elastic_complementarity=ElasticComplementaritySettings(initial=1.0),
        full_step_queue=FullStepQueueSettings(enabled=True),
        force_support=ForceSupportSettings(distance=1e-3),
        polish=ForcePolishSettings(enabled=True),
    )
    names = [part.name for part in loop_parts(settings)]
    assert names == ["guards", "elastic_complementarity", "full_step_queue", "force_support", "force_polish"]


def test_elastic_weight_grows_per_stage_to_its_cap():
    elastic = ElasticComplementaritySettings(initial=30.0, growth=2.0, maximum=100.0)
    assert [elastic.weight(j) for j in range(4)] == [30.0, 60.0, 100.0, 100.0]
    assert ElasticComplementaritySettings().weight(3) is None
