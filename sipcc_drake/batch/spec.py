"""A batch spec (docs/batch_schema.md) read, checked and expanded into runs with stable ids.

A spec names robots, objects (with poses), starts (named, circle grids, random approach
directions with a seed) and settings; every combination is one run. The expansion is
deterministic (the spec's order: robot, object, pose, start, oracle, restarts), and each run's id
is a hash of everything that decides its result (the case and the run settings), so that an
output folder knows which runs it holds whatever order or spec they came from.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.grasp.approach_starts import parse_approach_start, random_approaches
from sipcc_drake.grasp.case import GraspCase
from sipcc_drake.grasp.case_start import parse_circle_start
from sipcc_drake.grasp.oracles import ORACLES
from sipcc_drake.grasp.restarts import RestartSettings
from sipcc_drake.grasp.sweep_starts import MAX_GAP_M, SWEEP_ANGLES_DEG, SWEEP_GAPS_M
from sipcc_drake.json_file import json_type, read_json_file
from sipcc_drake.models.registry import (
    MESH_SUFFIXES,
    OBJECT_DESCRIPTION_SUFFIXES,
    OBJECTS,
    ROBOT_SUFFIXES,
    ROBOTS,
    locate_model,
)

SPEC_VERSION = 1
#: Hex digits of a run id (of its SHA-256).
RUN_ID_LENGTH = 16
#: Most runs one spec may expand to (a typo in a grid should not queue a million solves).
MAX_RUNS = 100_000
HOLD_ENGINES = ("drake", "mujoco", "both")
SOLVERS = ("snopt", "ipopt")

TOP_FIELDS = ("schema_version", "name", "robots", "objects", "object_poses", "starts", "settings")
OBJECT_FIELDS = ("name", "mass", "com", "friction", "poses")


@dataclass(frozen=True)
class RunSettings:
    """How one run is solved and checked (the spec's ``settings``, one oracle and restart count).

    oracle: LSO, MVO or GSO. restarts: attempts after a stall (0: the paper's single run).
    max_iters: outer iterations at most (None: the solver's default). time_limit_s: wall clock of
    the solve, s (None: none). solver: snopt or ipopt. guards: guard points for thin-walled
    objects (False: as in the paper). hold_check: converged must also hold in physics (as
    sipcc-grasp does by default), with hold_engine and, if hold_push, the six pushes in the
    report; True by default since session 10 (a dataset's "success" should be a held grasp; it
    costs a Drake settle per converged attempt: 3-46 s each on the real hands, measured at
    load). A spec that sets it keeps its meaning, and one that does not gets other run ids than
    before (run_id hashes these settings), so an old output folder's unchecked runs are never
    counted as checked ones.
    check_cloud_spacing: the independent checker's surface sampling, m.
    """

    oracle: str = "LSO"
    restarts: int = RestartSettings().max_restarts
    max_iters: int | None = None
    time_limit_s: float | None = None
    solver: str = "snopt"
    guards: bool = True
    hold_check: bool = True
    hold_engine: str = "drake"
    hold_push: bool = False
    check_cloud_spacing: float = 1e-3


@dataclass(frozen=True)
class Run:
    """One run of a batch: its id, position in the expansion, case and settings."""

    id: str
    index: int
    case: GraspCase
    settings: RunSettings

    def describe(self) -> dict:
        """The run as plain JSON: id, index, case, settings (what a worker is handed)."""
        return {"id": self.id, "index": self.index, "case": _case_json(self.case),
                "settings": dataclasses.asdict(self.settings)}

    @staticmethod
    def from_json(data: dict) -> Run:
        """The Run that describe() wrote."""
        case = dict(data["case"])
        for key in ("com", "object_pose"):
            if case.get(key) is not None:
                case[key] = tuple(case[key])
        return Run(id=data["id"], index=int(data["index"]), case=GraspCase(**case),
                   settings=RunSettings(**data["settings"]))


@dataclass(frozen=True)
class BatchSpec:
    """A read spec: its name, where it came from, its runs (deduplicated, in expansion order)."""

    name: str
    path: str | None
    runs: tuple[Run, ...]
    n_duplicates: int = 0


def _case_json(case: GraspCase) -> dict:
    data = dataclasses.asdict(case)
    for key in ("com", "object_pose"):
        if data[key] is not None:
            data[key] = list(data[key])
    return data


def run_id(case: GraspCase, settings: RunSettings) -> str:
    """The run's id: the first RUN_ID_LENGTH hex digits of the SHA-256 of its case and settings as
    canonical JSON (sorted keys, no spaces): the same run gets the same id in any spec."""
    text = json.dumps({"case": _case_json(case), "settings": dataclasses.asdict(settings)},
                      sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:RUN_ID_LENGTH]


# --------------------------------------------------------------------------- reading


def load_spec(path: str | Path) -> BatchSpec:
    """Read a spec file (.json; .yaml/.yml when PyYAML is installed) and expand it.

    InputError naming the file and the field (``objects[1].poses[0]``) for anything malformed.
    Relative model and start-file paths are taken relative to the spec's folder.
    """
    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        data = _read_yaml(path)
    else:
        data = read_json_file(path, "batch spec")
    return expand_spec(data, where=f"batch spec {str(path)!r}", base_dir=path.resolve().parent)


def _read_yaml(path: Path) -> Any:
    try:
        import yaml
    except ImportError as e:
        raise InputError(f"batch spec {str(path)!r}: YAML needs PyYAML (pip install pyyaml); "
                         "or write the spec as JSON") from e
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8-sig"))
    except FileNotFoundError as e:
        raise InputError(f"batch spec {str(path)!r} not found") from e
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise InputError(f"batch spec {str(path)!r} is not readable YAML: {e}") from e


class _Where:
    """Names a field of the spec in error messages: ``batch spec 'x.json': objects[1].poses``."""

    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, field: str, message: str) -> InputError:
        return InputError(f"{self.source}: {field}: {message}")


def expand_spec(data: Any, *, where: str = "batch spec", base_dir: Path | None = None) -> BatchSpec:
    """The BatchSpec of a parsed spec (a dict as docs/batch_schema.md describes); InputError naming
    the field otherwise. base_dir: the folder relative paths are taken from (default: the
    current one)."""
    w = _Where(where)
    base = Path.cwd() if base_dir is None else Path(base_dir)
    if not isinstance(data, dict):
        raise w.error("(top level)", f"expected a JSON object, got {json_type(data)}")
    _known(w, "(top level)", data, TOP_FIELDS)
    version = data.get("schema_version", SPEC_VERSION)
    if version != SPEC_VERSION:
        raise w.error("schema_version", f"must be {SPEC_VERSION}, got {version!r}")
    name = data.get("name", "batch")
    if not isinstance(name, str) or not name.strip():
        raise w.error("name", f"must be a non-empty string, got {name!r}")

    robots = [_model(w, f"robots[{i}]", r, "robot", ROBOTS, ROBOT_SUFFIXES, base)
              for i, r in enumerate(_list(w, "robots", data.get("robots", ["gripper"])))]
    default_poses = [_pose(w, f"object_poses[{i}]", p)
                     for i, p in enumerate(_list(w, "object_poses", data.get("object_poses", [None])))]
    objects = [_object(w, f"objects[{i}]", o, default_poses, base)
               for i, o in enumerate(_list(w, "objects", data.get("objects")))]
    if "starts" not in data:
        raise w.error("starts", "is required: a list of starts (\"close\", \"far\", {\"circle\": ...}, "
                                "{\"random\": ...}, ...)")
    starts = [s for i, entry in enumerate(_list(w, "starts", data["starts"]))
              for s in _starts(w, f"starts[{i}]", entry, base)]
    settings, oracles, restarts = _settings(w, data.get("settings", {}))

    runs: list[Run] = []
    seen: set[str] = set()
    duplicates = 0
    total = len(robots) * sum(len(o["poses"]) for o in objects) * len(starts) * len(oracles) * len(restarts)
    if total > MAX_RUNS:
        raise w.error("(top level)", f"expands to {total} runs, more than {MAX_RUNS}; split it")
    for robot in robots:
        for obj in objects:
            for pose in obj["poses"]:
                for start in starts:
                    case = GraspCase(robot=robot, object=obj["name"], mass=obj["mass"], com=obj["com"],
                                     friction=obj["friction"], object_pose=pose, start=start,
                                     cloud_res=settings["cloud_res"], sdf_res=settings["sdf_res"],
                                     seed=settings["seed"])
                    for oracle in oracles:
                        for n_restarts in restarts:
                            run_settings = RunSettings(oracle=oracle, restarts=n_restarts,
                                                       **settings["run"])
                            rid = run_id(case, run_settings)
                            if rid in seen:
                                duplicates += 1
                                continue
                            seen.add(rid)
                            runs.append(Run(id=rid, index=len(runs), case=case, settings=run_settings))
    if not runs:
        raise w.error("(top level)", "expands to no run")
    return BatchSpec(name=name.strip(), path=None if base_dir is None else where, runs=tuple(runs),
                     n_duplicates=duplicates)


def _known(w: _Where, field: str, data: dict, known: tuple[str, ...]) -> None:
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise w.error(field, f"unknown field {unknown[0]!r}; known: {', '.join(known)}")


def _list(w: _Where, field: str, value: Any) -> list:
    if value is None:
        raise w.error(field, "is required: a non-empty list")
    if not isinstance(value, list) or not value:
        raise w.error(field, f"must be a non-empty list, got {json_type(value)}"
                      + (" (empty)" if isinstance(value, list) else ""))
    return value


def _number(w: _Where, field: str, value: Any, *, low: float | None = None, high: float | None = None,
            positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise w.error(field, f"must be a finite number, got {value!r}")
    value = float(value)
    if positive and not value > 0:
        raise w.error(field, f"must be > 0, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise w.error(field, f"must be in [{low:g}, {high:g}], got {value!r}")
    return value


def _integer(w: _Where, field: str, value: Any, *, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise w.error(field, f"must be a whole number >= {low}, got {value!r}")
    return value


def _bool(w: _Where, field: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise w.error(field, f"must be true or false, got {value!r}")
    return value


def _model(w: _Where, field: str, value: Any, kind: str, registry: dict, suffixes: tuple, base: Path) -> str:
    """A built-in name as it is, or a file path made absolute (relative to the spec's folder)."""
    if not isinstance(value, str) or not value.strip():
        raise w.error(field, f"must be a {kind} name ({', '.join(sorted(registry))}) or a file path, "
                             f"got {value!r}")
    value = value.strip()
    if value in registry:
        return value
    try:
        path, _ = locate_model(kind, f"{kind} description", value, registry, suffixes)
    except ModelError as e:
        raise w.error(field, str(e)) from e
    path = path if path.is_absolute() else base / path
    if not path.is_file():
        raise w.error(field, f"{kind} file {str(path)!r} does not exist")
    return str(path)


def _pose(w: _Where, field: str, value: Any) -> tuple[float, ...] | None:
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 6:
        raise w.error(field, f"must be null or [x, y, z, roll, pitch, yaw] (m, rad), got {value!r}")
    return tuple(_number(w, f"{field}[{k}]", v) for k, v in enumerate(value))


def _object(w: _Where, field: str, value: Any, default_poses: list, base: Path) -> dict:
    suffixes = OBJECT_DESCRIPTION_SUFFIXES + MESH_SUFFIXES
    if isinstance(value, str):
        value = {"name": value}
    if not isinstance(value, dict):
        raise w.error(field, f"must be an object name or {{\"name\": ..., \"poses\": [...]}}, "
                             f"got {json_type(value)}")
    _known(w, field, value, OBJECT_FIELDS)
    if "name" not in value:
        raise w.error(f"{field}.name", "is required")
    out = {"name": _model(w, f"{field}.name", value["name"], "object", OBJECTS, suffixes, base)}
    mass = value.get("mass")
    out["mass"] = None if mass is None else _number(w, f"{field}.mass", mass, positive=True)
    friction = value.get("friction")
    out["friction"] = None if friction is None else _number(w, f"{field}.friction", friction, positive=True)
    com = value.get("com")
    if com is not None and (not isinstance(com, list) or len(com) != 3):
        raise w.error(f"{field}.com", f"must be null or [x, y, z] (m, object frame), got {com!r}")
    out["com"] = None if com is None else tuple(_number(w, f"{field}.com[{k}]", v) for k, v in enumerate(com))
    if "poses" in value:
        out["poses"] = [_pose(w, f"{field}.poses[{k}]", p)
                        for k, p in enumerate(_list(w, f"{field}.poses", value["poses"]))]
    else:
        out["poses"] = list(default_poses)
    return out


def _starts(w: _Where, field: str, value: Any, base: Path) -> list[str]:
    """The start texts (GraspCase.start) of one entry of ``starts``."""
    if isinstance(value, str):
        text = value.strip()
        if not text:
            raise w.error(field, "must be a non-empty start")
        try:
            parse_circle_start(text)
            parse_approach_start(text)
        except InputError as e:
            raise w.error(field, e.problem) from e
        if text.lower().endswith(".json"):
            path = Path(text) if Path(text).is_absolute() else base / text
            if not path.is_file():
                raise w.error(field, f"start file {str(path)!r} does not exist")
            return [str(path)]
        return [text]
    if isinstance(value, dict) and len(value) == 1 and "circle" in value:
        grid = value["circle"]
        if not isinstance(grid, dict):
            raise w.error(f"{field}.circle", f"must be an object {{\"angles_deg\": [...], \"gaps_m\": "
                                             f"[...]}}, got {json_type(grid)}")
        _known(w, f"{field}.circle", grid, ("angles_deg", "gaps_m"))
        angles = [_number(w, f"{field}.circle.angles_deg[{k}]", a)
                  for k, a in enumerate(_list(w, f"{field}.circle.angles_deg",
                                              grid.get("angles_deg", list(SWEEP_ANGLES_DEG))))]
        gap_list = _list(w, f"{field}.circle.gaps_m", grid.get("gaps_m", list(SWEEP_GAPS_M)))
        gaps = [_number(w, f"{field}.circle.gaps_m[{k}]", g, low=0.0, high=MAX_GAP_M)
                for k, g in enumerate(gap_list)]
        return [f"circle:{a:g}:{g:g}" for g in gaps for a in angles]
    if isinstance(value, dict) and len(value) == 1 and "random" in value:
        rnd = value["random"]
        if not isinstance(rnd, dict):
            raise w.error(f"{field}.random", "must be an object {\"count\": N, \"seed\": S, "
                                             f"\"gap_m\": G}}, got {json_type(rnd)}")
        _known(w, f"{field}.random", rnd, ("count", "seed", "gap_m", "gaps_m"))
        count = _integer(w, f"{field}.random.count", rnd.get("count"), low=1)
        seed = _integer(w, f"{field}.random.seed", rnd.get("seed", 0), low=0)
        if "gap_m" in rnd and "gaps_m" in rnd:
            raise w.error(f"{field}.random", "give gap_m or gaps_m, not both")
        gaps = rnd["gaps_m"] if "gaps_m" in rnd else [rnd.get("gap_m", SWEEP_GAPS_M[0])]
        gaps = [_number(w, f"{field}.random.gaps_m[{k}]", g, low=0.0, high=MAX_GAP_M)
                for k, g in enumerate(_list(w, f"{field}.random.gaps_m", gaps))]
        return [s for g in gaps for s in random_approaches(count, seed, g)]
    raise w.error(field, "must be a start text (close, far, circle:ANGLE:GAP, approach:AZ:EL:ROLL:GAP, a "
                         "named start of the robot, a JSON file) or {\"circle\": {...}} or "
                         f"{{\"random\": {{...}}}}, got {json.dumps(value)[:80]}")


SETTINGS_FIELDS = ("oracle", "restarts", "cloud_res", "sdf_res", "seed", "max_iters", "time_limit_s",
                   "solver", "guards", "hold_check", "hold_engine", "hold_push", "check_cloud_spacing")


def _settings(w: _Where, value: Any) -> tuple[dict, list[str], list[int]]:
    """(case and run fields, oracles, restart counts) of the spec's ``settings``."""
    if not isinstance(value, dict):
        raise w.error("settings", f"must be a JSON object, got {json_type(value)}")
    _known(w, "settings", value, SETTINGS_FIELDS)
    default = RunSettings()
    oracles = value.get("oracle", default.oracle)
    oracles = _list(w, "settings.oracle", oracles if isinstance(oracles, list) else [oracles])
    for k, o in enumerate(oracles):
        if not isinstance(o, str) or o.upper() not in ORACLES:
            raise w.error(f"settings.oracle[{k}]" if len(oracles) > 1 else "settings.oracle",
                          f"must be one of {', '.join(sorted(ORACLES))}, got {o!r}")
    oracles = list(dict.fromkeys(o.upper() for o in oracles))
    restarts = value.get("restarts", default.restarts)
    restarts = _list(w, "settings.restarts", restarts if isinstance(restarts, list) else [restarts])
    restarts = list(dict.fromkeys(_integer(w, "settings.restarts", r, low=0) for r in restarts))

    def optional(key, check):
        return None if value.get(key) is None else check(key, value[key])

    out = {
        "cloud_res": optional("cloud_res", lambda k, v: _number(w, f"settings.{k}", v, positive=True)),
        "sdf_res": optional("sdf_res", lambda k, v: _number(w, f"settings.{k}", v, positive=True)),
        "seed": _integer(w, "settings.seed", value.get("seed", 0), low=0),
    }
    solver = value.get("solver", default.solver)
    if solver not in SOLVERS:
        raise w.error("settings.solver", f"must be one of {', '.join(SOLVERS)}, got {solver!r}")
    engine = value.get("hold_engine", default.hold_engine)
    if engine not in HOLD_ENGINES:
        raise w.error("settings.hold_engine", f"must be one of {', '.join(HOLD_ENGINES)}, got {engine!r}")
    out["run"] = {
        "max_iters": optional("max_iters", lambda k, v: _integer(w, f"settings.{k}", v, low=1)),
        "time_limit_s": optional("time_limit_s", lambda k, v: _number(w, f"settings.{k}", v, positive=True)),
        "solver": solver,
        "guards": _bool(w, "settings.guards", value.get("guards", default.guards)),
        "hold_check": _bool(w, "settings.hold_check", value.get("hold_check", default.hold_check)),
        "hold_engine": engine,
        "hold_push": _bool(w, "settings.hold_push", value.get("hold_push", default.hold_push)),
        "check_cloud_spacing": _number(w, "settings.check_cloud_spacing",
                                       value.get("check_cloud_spacing", default.check_cloud_spacing),
                                       positive=True),
    }
    return out, oracles, restarts
