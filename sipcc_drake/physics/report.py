"""Verdicts of a hold check, and their JSON form (docs/hold_schema.md).

An engine's run_hold returns a plain dict (engine_contract.md); ``EngineRun.from_dict`` reads
it into dataclasses, and ``HoldReport`` gathers the runs of one or more engines, with and
without feed-forward, into one verdict.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from sipcc_drake.errors import InputError

SCHEMA_VERSION = 1

#: What the feed-forward run and the control run (no feed-forward) together say.
HOLD_KINDS = {
    "cradle": "holds without feed-forward torques (the links carry the object where they stand)",
    "squeeze": "holds only with the feed-forward torques (the contact forces must be pressed)",
    "falls": "holds in neither run",
    "pushed_out": "holds without feed-forward but not with it",
}


@dataclass(frozen=True)
class SettleVerdict:
    """The settle phase: motion of the object relative to the result's pose (m, degrees, s)."""

    passed: bool
    translation_m: float
    rotation_deg: float
    drift_translation_m: float
    drift_rotation_deg: float
    duration_s: float


@dataclass(frozen=True)
class PushVerdict:
    """One push: force in W (N) and the object's largest motion from the settled pose (m, degrees)."""

    direction: str
    force_N: tuple[float, float, float]
    passed: bool
    translation_m: float
    rotation_deg: float


@dataclass(frozen=True)
class EngineRun:
    """One run_hold call: an engine, with or without feed-forward.

    extra: the fields the engine added beyond the contract (timings, model parameters, ...).
    """

    engine: str
    feed_forward: bool
    settle: SettleVerdict
    pushes: tuple[PushVerdict, ...]
    wall_time_s: float
    notes: tuple[str, ...]
    extra: dict = field(default_factory=dict)

    @property
    def held(self) -> bool:
        """The settle passed and every push (if any) passed."""
        return self.settle.passed and all(p.passed for p in self.pushes)

    @classmethod
    def from_dict(cls, data: dict) -> EngineRun:
        """Read an engine's dict, checking the contract's fields (InputError names a missing one)."""
        try:
            settle = data["settle"]
            run = cls(
                engine=str(data["engine"]),
                feed_forward=bool(data["feed_forward"]),
                settle=SettleVerdict(**{f.name: settle[f.name] for f in dataclasses.fields(SettleVerdict)}),
                pushes=tuple(
                    PushVerdict(
                        direction=p["direction"],
                        force_N=tuple(float(v) for v in p["force_N"]),
                        passed=bool(p["passed"]),
                        translation_m=float(p["translation_m"]),
                        rotation_deg=float(p["rotation_deg"]),
                    )
                    for p in data["pushes"]
                ),
                wall_time_s=float(data["wall_time_s"]),
                notes=tuple(str(n) for n in data["notes"]),
                extra={
                    k: v
                    for k, v in data.items()
                    if k not in ("engine", "feed_forward", "settle", "pushes", "wall_time_s", "notes")
                },
            )
        except (KeyError, TypeError) as e:
            raise InputError(
                f"engine {data.get('engine', '?')!r} returned a dict without the contract's "
                f"field {e} (sipcc_drake/physics/engine_contract.md)"
            ) from e
        run.extra["settle_extra"] = {
            k: v for k, v in settle.items() if k not in {f.name for f in dataclasses.fields(SettleVerdict)}
        }
        return run

    def to_json(self) -> dict:
        """Return the contract's dict again (plus `held`), the engine's extra fields kept."""
        extra = dict(self.extra)
        settle_extra = extra.pop("settle_extra", {})
        out = {
            "engine": self.engine,
            "feed_forward": self.feed_forward,
            "held": self.held,
            "settle": {**dataclasses.asdict(self.settle), **settle_extra},
            "pushes": [{**dataclasses.asdict(p), "force_N": list(p.force_N)} for p in self.pushes],
            "wall_time_s": self.wall_time_s,
            "notes": list(self.notes),
        }
        out.update(extra)
        return _finite(out)


@dataclass(frozen=True)
class EngineVerdict:
    """One engine's runs on a result: the judged run, and the other feed-forward setting if run.

    judged: the run that decides `held` (feed-forward by default; the control run with
        --no-feed-forward). control: the other run, or None when it was not run.
    kind: one of HOLD_KINDS when both runs exist, else None.
    """

    engine: str
    judged: EngineRun
    control: EngineRun | None

    @property
    def held(self) -> bool:
        """The judged run held."""
        return self.judged.held

    @property
    def kind(self) -> str | None:
        """One of HOLD_KINDS from the two runs' settles, or None without a control run."""
        if self.control is None:
            return None
        with_ff, without = (
            (self.judged, self.control) if self.judged.feed_forward else (self.control, self.judged)
        )
        if with_ff.settle.passed:
            return "cradle" if without.settle.passed else "squeeze"
        return "pushed_out" if without.settle.passed else "falls"

    @property
    def runs(self) -> list[EngineRun]:
        """The judged run, then the control run if there is one."""
        return [self.judged] + ([self.control] if self.control is not None else [])


@dataclass(frozen=True)
class HoldReport:
    """The hold check of one result: every engine's verdict, and where the engines disagree.

    source: the result file (or "<result>"). held: every engine's judged run held.
    settings: the HoldSettings used, as a dict. joint_hold: "position" (the stiff hold of a
    plain result) or "squeeze" (a robust result's, HoldSettings.squeeze_joint_stiffness).
    """

    source: str
    object_name: str
    robot_name: str
    verdicts: tuple[EngineVerdict, ...]
    settings: dict
    push: bool
    wall_time_s: float
    joint_hold: str = "position"

    @property
    def held(self) -> bool:
        """Every engine's judged run held."""
        return all(v.held for v in self.verdicts)

    @property
    def disagreements(self) -> list[str]:
        """One sentence per verdict on which two engines differ (empty with one engine)."""
        out: list[str] = []
        if len(self.verdicts) < 2:
            return out
        first, *others = self.verdicts
        for other in others:
            pair = f"{first.engine} vs {other.engine}"
            for a, b in _matching_runs(first, other):
                label = "with feed-forward" if a.feed_forward else "without feed-forward"
                if a.settle.passed != b.settle.passed:
                    out.append(
                        f"{pair}, settle {label}: {_word(a.settle.passed)} vs {_word(b.settle.passed)} "
                        f"({a.settle.translation_m * 1000:.1f} vs {b.settle.translation_m * 1000:.1f} mm, "
                        f"{a.settle.rotation_deg:.1f} vs {b.settle.rotation_deg:.1f} deg)"
                    )
                pushes_b = {p.direction: p for p in b.pushes}
                for p in a.pushes:
                    q = pushes_b.get(p.direction)
                    if q is not None and p.passed != q.passed:
                        out.append(
                            f"{pair}, push {p.direction} {label}: {_word(p.passed)} vs {_word(q.passed)} "
                            f"({p.translation_m * 1000:.1f} vs {q.translation_m * 1000:.1f} mm)"
                        )
            if first.kind and other.kind and first.kind != other.kind:
                out.append(f"{pair}: {first.kind} vs {other.kind}")
        return out

    def to_json(self) -> dict:
        """docs/hold_schema.md."""
        return _finite(
            {
                "schema_version": SCHEMA_VERSION,
                "source": self.source,
                "object": self.object_name,
                "robot": self.robot_name,
                "held": self.held,
                "push": self.push,
                "engines": {
                    v.engine: {
                        "held": v.held,
                        "kind": v.kind,
                        "judged_feed_forward": v.judged.feed_forward,
                        "runs": [run.to_json() for run in v.runs],
                    }
                    for v in self.verdicts
                },
                "disagreements": self.disagreements,
                "settings": self.settings,
                "joint_hold": self.joint_hold,
                "wall_time_s": self.wall_time_s,
            }
        )

    def summary_lines(self) -> list[str]:
        """Return a few lines for a terminal."""
        lines = [
            f"hold check of {self.source} ({self.robot_name}, {self.object_name}): "
            f"{'HELD' if self.held else 'DID NOT HOLD'}"
        ]
        if self.joint_hold == "squeeze":
            stiffness = self.settings.get("joint_stiffness", 0.0)
            lines.append(f"  robust result: joints held at {stiffness:g} N*m/rad, pressing with its "
                         "squeeze (hold_contacts)")
        for v in self.verdicts:
            kind = f", {v.kind}: {HOLD_KINDS[v.kind]}" if v.kind else ""
            lines.append(f"  {v.engine}: {'held' if v.held else 'did not hold'}{kind}")
            for run in v.runs:
                s = run.settle
                label = "feed-forward   " if run.feed_forward else "no feed-forward"
                lines.append(
                    f"    {label} settle {_word(s.passed):4s} {s.translation_m * 1000:8.2f} mm "
                    f"{s.rotation_deg:6.2f} deg  drift {s.drift_translation_m * 1000:.3f} mm "
                    f"{s.drift_rotation_deg:.3f} deg over the last part; {s.duration_s:.2f} s simulated, "
                    f"{run.wall_time_s:.1f} s wall"
                )
                for p in run.pushes:
                    lines.append(
                        f"      push {p.direction} {math.hypot(*p.force_N):.2f} N: {_word(p.passed):4s} "
                        f"{p.translation_m * 1000:8.2f} mm {p.rotation_deg:6.2f} deg"
                    )
        for d in self.disagreements:
            lines.append(f"  disagreement: {d}")
        return lines


def _matching_runs(a: EngineVerdict, b: EngineVerdict):
    by_ff = {run.feed_forward: run for run in b.runs}
    for run in a.runs:
        if run.feed_forward in by_ff:
            yield run, by_ff[run.feed_forward]


def _word(passed: bool) -> str:
    return "pass" if passed else "fail"


def _finite(value):
    """JSON-ready copy: non-finite floats become None (JSON has no inf or nan)."""
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
