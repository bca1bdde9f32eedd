"""sipcc_drake.batch.spec: a spec is checked field by field and expands to the same runs every time."""

from __future__ import annotations

import json

import pytest

from sipcc_drake.batch import expand_spec, load_spec, run_id
from sipcc_drake.batch.spec import RunSettings
from sipcc_drake.errors import InputError
from sipcc_drake.grasp.case import GraspCase

SPEC = {
    "name": "t",
    "robots": ["gripper"],
    "objects": ["sphere", {"name": "bowl", "poses": [[0, 0, 0, 0, 0, 0], [0, 0, 0.01, 0, 0, 0.5]]}],
    "starts": ["close", {"circle": {"angles_deg": [0, 90], "gaps_m": [0.005]}},
               {"random": {"count": 3, "seed": 4, "gap_m": 0.01}}],
    "settings": {"oracle": ["LSO", "MVO"], "restarts": 0, "cloud_res": 3e-3, "sdf_res": 3e-3},
}


def test_expansion_counts_every_combination():
    """robots x (object poses) x starts x oracles: 1 x (1 + 2) x (1 + 2 + 3) x 2 = 36 runs, ids unique."""
    spec = expand_spec(SPEC)
    assert len(spec.runs) == 36 and len({r.id for r in spec.runs}) == 36
    assert [r.index for r in spec.runs] == list(range(36))
    assert spec.runs[0].case.start == "close" and spec.runs[0].settings.oracle == "LSO"
    assert spec.runs[1].settings.oracle == "MVO"
    assert {r.case.start for r in spec.runs} >= {"circle:0:0.005", "circle:90:0.005"}
    assert sum(r.case.start.startswith("approach:") for r in spec.runs) == 3 * 3 * 2


def test_expansion_is_deterministic_and_ids_do_not_depend_on_order():
    """The same spec gives the same runs; reordering its lists changes the order, not the ids."""
    a, b = expand_spec(SPEC), expand_spec(json.loads(json.dumps(SPEC)))
    assert [r.describe() for r in a.runs] == [r.describe() for r in b.runs]
    reordered = dict(SPEC, starts=list(reversed(SPEC["starts"])), objects=list(reversed(SPEC["objects"])))
    c = expand_spec(reordered)
    assert {r.id for r in c.runs} == {r.id for r in a.runs}
    assert [r.id for r in c.runs] != [r.id for r in a.runs]


def test_run_id_changes_with_anything_that_decides_the_result():
    """The id hashes the case and the settings: another start, seed or oracle is another run."""
    case, settings = GraspCase(start="close"), RunSettings()
    base = run_id(case, settings)
    assert base == run_id(GraspCase(start="close"), RunSettings()) and len(base) == 16
    assert base != run_id(GraspCase(start="far"), settings)
    assert base != run_id(GraspCase(start="close", seed=1), settings)
    assert base != run_id(case, RunSettings(oracle="MVO"))


def test_the_hold_check_is_on_unless_a_spec_turns_it_off():
    """A spec without settings.hold_check checks the hold (Drake, no pushes); one that sets it
    false keeps its meaning; the two are different runs (other ids), so a folder's unchecked runs
    are never taken for checked ones."""
    plain = {"objects": ["sphere"], "starts": ["close"]}
    default = expand_spec(plain).runs[0]
    off = expand_spec(dict(plain, settings={"hold_check": False})).runs[0]
    on = expand_spec(dict(plain, settings={"hold_check": True})).runs[0]
    assert default.settings.hold_check is True and default.settings.hold_engine == "drake"
    assert default.settings.hold_push is False
    assert off.settings.hold_check is False and on.settings.hold_check is True
    assert default.id == on.id != off.id


def test_duplicates_are_dropped_once():
    """A start listed twice is one run; the spec says how many were dropped."""
    spec = expand_spec({"objects": ["sphere"], "starts": ["close", "close", "far"]})
    assert len(spec.runs) == 2 and spec.n_duplicates == 1


def test_yaml_and_json_specs_expand_alike(tmp_path):
    """A YAML spec (PyYAML installed) gives the runs of the same spec in JSON."""
    pytest.importorskip("yaml")
    (tmp_path / "s.json").write_text(json.dumps(SPEC))
    import yaml

    (tmp_path / "s.yaml").write_text(yaml.safe_dump(SPEC))
    ids = [[r.id for r in load_spec(tmp_path / name).runs] for name in ("s.json", "s.yaml")]
    assert ids[0] == ids[1]


def test_relative_model_paths_are_taken_from_the_spec_folder(tmp_path):
    """An object file named relative to the spec is found beside it (and made absolute in the case)."""
    (tmp_path / "thing.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "s.json").write_text(json.dumps({"objects": [{"name": "thing.obj", "mass": 0.2}],
                                                 "starts": ["close"]}))
    run = load_spec(tmp_path / "s.json").runs[0]
    assert run.case.object == str(tmp_path / "thing.obj") and run.case.mass == 0.2


@pytest.mark.parametrize("change, field", [
    ({"objects": []}, "objects"),
    ({"objects": ["teapot"]}, "objects[0].name"),
    ({"objects": [{"name": "sphere", "poses": [[0, 0, 0]]}]}, "objects[0].poses[0]"),
    ({"objects": [{"name": "sphere", "mass": -1}]}, "objects[0].mass"),
    ({"objects": [{"name": "sphere", "colour": "red"}]}, "objects[0]"),
    ({"robots": ["octopus"]}, "robots[0]"),
    ({"starts": ["circle:abc:0.01"]}, "starts[0]"),
    ({"starts": ["approach:0:120:0:0.01"]}, "starts[0]"),
    ({"starts": [{"circle": {"gaps_m": [1.0]}}]}, "starts[0].circle.gaps_m[0]"),
    ({"starts": [{"random": {"count": 0}}]}, "starts[0].random.count"),
    ({"starts": [{"spiral": {}}]}, "starts[0]"),
    ({"starts": ["missing_start.json"]}, "starts[0]"),
    ({"settings": {"oracle": "XYZ"}}, "settings.oracle"),
    ({"settings": {"restarts": -1}}, "settings.restarts"),
    ({"settings": {"cloud_res": 0}}, "settings.cloud_res"),
    ({"settings": {"max_iters": 1.5}}, "settings.max_iters"),
    ({"settings": {"hold_engine": "bullet"}}, "settings.hold_engine"),
    ({"settings": {"hold_check": "yes"}}, "settings.hold_check"),
    ({"settings": {"tolerance": 1}}, "settings"),
    ({"schema_version": 2}, "schema_version"),
    ({"extra": 1}, "(top level)"),
])
def test_bad_fields_are_named(change, field):
    """Each malformed field is an InputError naming the spec and that field."""
    spec = dict({"objects": ["sphere"], "starts": ["close"]}, **change)
    with pytest.raises(InputError) as info:
        expand_spec(spec, where="batch spec 'x.json'")
    assert str(info.value).startswith(f"batch spec 'x.json': {field}: "), str(info.value)


def test_missing_starts_and_unreadable_files_are_input_errors(tmp_path):
    """No starts, a file that is not JSON and a missing file are each one InputError naming the file."""
    with pytest.raises(InputError, match="starts: is required"):
        expand_spec({"objects": ["sphere"]})
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InputError, match="bad.json"):
        load_spec(tmp_path / "bad.json")
    with pytest.raises(InputError, match="not found"):
        load_spec(tmp_path / "nope.json")
