"""Fresh attempts from perturbed starts when a grasp run stalls (ours; the paper has none).

A run that stalls is caught in a local minimum of the merit: typically the contacts lie
nearly on a line and the residual is a torque no force at the current contacts can cancel
(see the README, "How the solver departs from the paper"). No step of the local method leaves
it; a slightly different start, searched more widely, often does not enter it. So an attempt
is stopped once its best success-test score (the sum of the test's quantities over their tolerances) has not
improved by the factor ``stall_gain`` within ``stall_window`` outer iterations, counted from
the end of the approach, the first iterations in which the robot moves toward the object before
any contact carries force (the score does not move then, however well the robot closes in: bowl,
close start, 20 such iterations before converging). The approach ends when the score first
falls below its first value, or once contacts have carried force in ``approach_force_iterations``
outer iterations, whichever comes first: a run whose contacts carry force while its score never
falls is not approaching (Psyonic, wine glass, auto candidate 1: 78 iterations, forces on, score
never below the first), but a finger that brushes the object for a few iterations on its way in
has not ended the approach (Talos gripper, box, seed 0: loads in 6 scattered iterations, its
score above the first, then a balanced grasp at iteration 38). The next one starts
from the user's start turned and shifted at random, by default with the global score oracle
(GSO: the whole cloud, where the first attempt's LSO searched near each link's closest point).
The user's start stays the reference of the objective. The outer-iteration and wall-clock
limits are shared by all attempts; the last one is never cut short, so its status is the
solver's own.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.grasp.oracles import DEFAULT_ORACLE, ORACLES
from sipcc_drake.grasp.result import GraspResult
from sipcc_drake.grasp.settings import default_grasp_solver_settings
from sipcc_drake.grasp.setup import GraspSetup
from sipcc_drake.grasp.solve import solve_grasp
from sipcc_drake.sipcc import SipccSettings, SipccStatus

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class RestartSettings:
    """When an attempt counts as stalled, and how the next one's start is drawn.

    max_restarts: attempts after the first (0: a single run, as solve_grasp). The default 5 is
        what sipcc-grasp and make table1 use: over the five gripper rows at cloud seeds 0-2,
        15 of 15 runs converge with it, 14 of 15 without (11 of 15 before guard points).
    stall_window: outer iterations in which the best score must improve by stall_gain.
    stall_min_iterations: no attempt is stopped before this many outer iterations.
    stall_gain: the best score must fall below stall_gain times its value stall_window
        iterations ago (0.5: halved).
    stall_rejections: this many consecutive rejected line searches after the approach also
        stall the attempt (the iterate has not moved: bowl far at seed 0 rejected every step
        from iteration 24 on, and waited until 34 for the score rule).
    rpy_perturbation: rad, half-width of the uniform turn added to the base roll, pitch, yaw.
    position_perturbation: m, half-width of the uniform shift added to the base x, y, z.
    stall_no_force_window: outer iterations in a row in which the iterate has not moved (step
        norm at most ``still_step``) that stall an attempt in which no contact has yet carried
        force (None: off). The score rule cannot see such a run (its score never falls below
        the first): the box (0.06 x 0.16 x 0.21 m) from the close start ran 100 iterations with
        a zero step and no force. An approach that moves (bowl, close start: 20 iterations
        without force before converging) is not stopped by it.
    stall_no_force_iterations: an attempt in which no contact has carried force after this many
        outer iterations stalls, moving or not (None: off).
    force_threshold: a contact carries force when its force components sum to more than this
        fraction of the object's weight.
    approach_force_iterations: outer iterations with a contact carrying force (in a row or not)
        that end the approach while the score has not fallen below its first value (1: the first
        load ends it). Default 10, one stall window: the Talos gripper on the box (seed 0, first
        candidate) brushes the box in 6 iterations before it closes on a balanced grasp (38
        iterations); with 1 it was stopped at 15 and no later candidate converged.
    still_step: the step norm at or below which the iterate has not moved.
    seed: of the perturbations (attempt i uses seed + i).
    restart_oracle: the oracle of the attempts after the first ("LSO", "MVO", "GSO"), or None
        for the first attempt's own. Default GSO: it scores the whole cloud and so reaches
        contacts the stalled local search did not; over the five gripper rows at cloud seeds
        0-2 (before guard points) LSO then GSO converged in 15 of 15 runs, LSO alone 13.
    """

    max_restarts: int = 5
    stall_window: int = 10
    stall_min_iterations: int = 15
    stall_gain: float = 0.5
    stall_rejections: int = 5
    stall_no_force_window: int | None = 10
    stall_no_force_iterations: int | None = 40
    force_threshold: float = 1e-4
    approach_force_iterations: int = 10
    still_step: float = 1e-9
    rpy_perturbation: float = 0.08
    position_perturbation: float = 0.01
    seed: int = 0
    restart_oracle: str | None = "GSO"

    def __post_init__(self) -> None:
        checks = [
            (self.max_restarts >= 0, "max_restarts", "must be >= 0"),
            (self.stall_window >= 1, "stall_window", "must be >= 1"),
            (self.stall_min_iterations >= 1, "stall_min_iterations", "must be >= 1"),
            (0.0 < self.stall_gain <= 1.0, "stall_gain", "must be in (0, 1]"),
            (self.stall_rejections >= 1, "stall_rejections", "must be >= 1"),
            (self.stall_no_force_window is None or self.stall_no_force_window >= 1, "stall_no_force_window",
             "must be None or >= 1"),
            (self.stall_no_force_iterations is None or self.stall_no_force_iterations >= 1,
             "stall_no_force_iterations", "must be None or >= 1"),
            (self.force_threshold >= 0, "force_threshold", "must be >= 0"),
            (self.approach_force_iterations >= 1, "approach_force_iterations", "must be >= 1"),
            (self.still_step >= 0, "still_step", "must be >= 0"),
            (self.rpy_perturbation >= 0, "rpy_perturbation", "must be >= 0 (rad)"),
            (self.position_perturbation >= 0, "position_perturbation", "must be >= 0 (m)"),
            (self.restart_oracle is None or self.restart_oracle in ORACLES, "restart_oracle",
             f"must be None or one of {sorted(ORACLES)}"),
        ]
        for ok, field, expected in checks:
            if not ok:
                raise InputError(f"RestartSettings.{field} = {getattr(self, field)!r}: {expected}")


class _StallDetector:
    """Callback that asks the solver to stop once the best score stops improving."""

    def __init__(self, restart: RestartSettings, termination, user: Callable | None,
                 can_stall: bool = True, weight: float = 0.0) -> None:
        self.restart, self.termination, self.user = restart, termination, user
        #: N: a contact whose force components sum to more than this carries force
        self.force_limit = restart.force_threshold * weight
        self.ever_force = False
        self.loaded_iterations = 0  # outer iterations in which a contact carried force
        self.still_in_a_row = 0
        #: why the attempt stalled ("score", "rejections", "no force"), None while it has not
        self.why: str | None = None
        self.can_stall = can_stall  # False for the last attempt: it runs to the limits
        self.best: list[float] = []  # best score after each outer iteration
        #: the end of the approach: the first iteration whose best score is below the first one, or
        #: the approach_force_iterations-th in which a contact carries force (None: still approaching)
        self.since: int | None = None
        self.stalled = self.user_stopped = False
        self.rejected_in_a_row = 0

    def new_stage(self) -> None:
        """A staged solve (the robust grasp's, grasp/robust.py) begins its next stage: a new
        problem whose scores do not compare with the last stage's, so the score, rejection and
        stillness rules start afresh, and a stall is the last stage's (whether a contact ever
        carried force is kept). Without this, a robust stage was stopped after 10 iterations, and
        every later one after its first, against the plain stage's converged score."""
        self.stalled, self.why = False, None
        self.best.clear()
        self.since = None
        self.rejected_in_a_row = self.still_in_a_row = 0

    def __call__(self, record, state) -> bool:
        if self.user is not None and self.user(record, state) is True:
            self.user_stopped = True
            return True
        score = state.metrics.scaled_violation(self.termination)
        self.best.append(min(score, self.best[-1]) if self.best else score)
        if self.since is None and self.best[-1] < self.best[0]:
            self.since = len(self.best) - 1  # the approach is over: the score has begun to fall
        k, w = len(self.best), self.restart.stall_window
        self.rejected_in_a_row = 0 if record.accepted else self.rejected_in_a_row + 1
        Z = getattr(state, "Z", None)  # None: the forces are not known, and the rule is off
        carried = Z is not None and bool(np.size(Z)) and float(np.max(np.sum(Z, axis=1))) > self.force_limit
        if Z is None or carried:
            self.ever_force = True
        self.loaded_iterations += int(carried)
        loaded_long_enough = self.loaded_iterations >= self.restart.approach_force_iterations
        if self.since is None and carried and loaded_long_enough:
            self.since = len(self.best) - 1  # the approach is over: contacts have carried force long enough
        step = float(getattr(record, "step_norm", np.inf))
        moved = record.accepted and not step <= self.restart.still_step
        self.still_in_a_row = 0 if moved else self.still_in_a_row + 1
        if self.can_stall and not self.ever_force and not record.passed:
            window, limit = self.restart.stall_no_force_window, self.restart.stall_no_force_iterations
            if (window is not None and self.still_in_a_row >= window) or (limit is not None and k >= limit):
                self.stalled, self.why = True, "no force"
                return True
        if (
            self.can_stall
            and self.since is not None
            and not record.passed
            and self.rejected_in_a_row >= self.restart.stall_rejections
        ):
            self.stalled, self.why = True, "rejections"
            return True
        if (
            self.can_stall
            and self.since is not None
            and k - 1 - self.since >= w
            and k >= self.restart.stall_min_iterations
            and not record.passed
            and not self.best[-1] < self.restart.stall_gain * self.best[-1 - w]
        ):
            self.stalled, self.why = True, "score"
            return True
        return False


def _perturbed(setup: GraspSetup, q_start: np.ndarray, restart: RestartSettings, attempt: int) -> np.ndarray:
    """q_start with the floating base turned and shifted at random (attempt 0: q_start itself)."""
    q = np.array(q_start, dtype=float)
    if attempt == 0:
        return q
    rng = np.random.default_rng(restart.seed + attempt)
    names = setup.scene.q_names()
    for axes, width in ((("base_roll", "base_pitch", "base_yaw"), restart.rpy_perturbation),
                        (("base_x", "base_y", "base_z"), restart.position_perturbation)):
        for name in axes:
            if name in names:
                q[names.index(name)] += rng.uniform(-width, width)
    lower, upper = setup.scene.joint_limits()
    return np.clip(q, lower, upper)


#: next_start(attempt) -> (setup, q_start, label) of a restart's own start (an auto start candidate,
#: grasp.auto_starts), or None: the first attempt's start perturbed at random.
NextStart = Callable[[int], "tuple[GraspSetup, np.ndarray, str] | None"]

#: verify(result) -> (accepted, report): a check of a converged attempt beyond the success test
#: (the apps pass the physics hold check); report is kept as the result's ``verification``.
Verifier = Callable[[GraspResult], tuple[bool, dict]]


def _verified(result: GraspResult, verify: Verifier | None) -> bool:
    """Run verify on a converged result (recording its report); False when it rejects it."""
    if verify is None or not result.converged:
        return result.converged
    accepted, report = verify(result)
    result.verification = report
    return bool(accepted)


def _rejected(result: GraspResult, why: str) -> None:
    """Mark a converged result that its verification rejected: status "rejected"."""
    result.sipcc = dataclasses.replace(
        result.sipcc, status=SipccStatus.REJECTED,
        reason=f"the success test passed ({result.sipcc.reason}) but {why}",
    )


def solve_grasp_with_restarts(
    setup: GraspSetup,
    q_start: np.ndarray,
    *,
    restart: RestartSettings = RestartSettings(),
    oracle: str = DEFAULT_ORACLE,
    settings: SipccSettings | None = None,
    callback: Callable | None = None,
    verify: Verifier | None = None,
    robust=None,
    next_start: NextStart | None = None,
) -> GraspResult:
    """solve_grasp, then up to restart.max_restarts fresh attempts from perturbed starts.

    next_start: gives attempt i >= 1 its own setup and start (the next auto start candidate,
    used unperturbed, and the reference of that attempt's objective); where it gives None, or
    is None, the attempt starts from q_start perturbed at random.

    Returns the first converged attempt that ``verify`` (when given) accepts, else the attempt
    whose returned iterate has the least success-test score (status "rejected" when it converged
    but verify rejected it); ``result.attempts`` lists every attempt. The limits of
    settings.termination (outer iterations, wall clock) hold for all attempts together.
    robust: a grasp.scenarios.RobustSettings (every attempt solves the robust grasp), or None.
    Without verify, converged means the success test only; only the apps (sipcc-grasp,
    sipcc-batch, table1) pass sipcc_drake.physics.hold_verifier by default, so that converged
    there also means held in a physics settle.
    """
    settings = settings or default_grasp_solver_settings()
    term = settings.termination
    if restart.max_restarts == 0:
        result = solve_grasp(
            setup, q_start, oracle=oracle, settings=settings, callback=callback, robust=robust
        )
        if result.converged and not _verified(result, verify):
            _rejected(result, "its verification rejected it")
        return result
    t0 = time.perf_counter()
    attempts: list[dict] = []
    best: tuple[float, int, GraspResult] | None = None
    iterations_left = term.max_outer_iterations
    for attempt in range(restart.max_restarts + 1):
        time_left = term.time_limit_s - (time.perf_counter() - t0)  # inf without a limit
        if attempt and (iterations_left < 1 or time_left <= 0):
            break
        budget = dataclasses.replace(term, max_outer_iterations=iterations_left, time_limit_s=time_left)
        own = next_start(attempt) if next_start is not None and attempt else None
        attempt_setup, reference, label = (setup, q_start, None) if own is None else own
        detector = _StallDetector(restart, term, callback, can_stall=attempt < restart.max_restarts,
                                  weight=float(attempt_setup.mass * np.linalg.norm(attempt_setup.gravity_W)))
        x0 = _perturbed(setup, q_start, restart, attempt) if own is None else np.array(reference, dtype=float)
        attempt_oracle = oracle if attempt == 0 or restart.restart_oracle is None else restart.restart_oracle
        result = solve_grasp(
            attempt_setup, reference, oracle=attempt_oracle,
            settings=dataclasses.replace(settings, termination=budget), callback=detector, x0=x0,
            robust=robust,
        )
        sip = result.sipcc
        score = sip.metrics.scaled_violation(term)
        converged = result.converged
        accepted = _verified(result, verify)
        attempts.append({
            "attempt": attempt,
            "status": "stalled" if detector.stalled and not converged
            else result.status if accepted or not converged else SipccStatus.REJECTED.value,
            "iterations": int(result.total_iterations),
            "time_s": float(result.total_time_s),
            "score": float(score),
            "converged": bool(converged),
            "oracle": attempt_oracle,
            "q_initial": [float(v) for v in x0],
            **({"stall": detector.why} if detector.stalled else {}),
            **({"start": label} if label is not None else {}),
            **({"verified": accepted} if verify is not None and converged else {}),
        })
        logger.info("grasp attempt %d: %s after %d iterations (score %.3g)",
                    attempt, attempts[-1]["status"], sip.iterations, score)
        iterations_left -= result.total_iterations
        # a converged attempt that its verification rejected ranks first among the rest
        rank = (0 if accepted else 1 if converged else 2, score)
        if best is None or rank < best[0]:
            best = (rank, attempt, result)
        if accepted or detector.user_stopped or result.status == "interrupted":
            break
    index, chosen = best[1], best[2]
    if best[0][0] == 1:  # converged, but no attempt passed the verification
        _rejected(chosen, f"its verification rejected it, as it did every converged attempt of "
                          f"{len(attempts)}; returned: attempt {index}")
    elif not chosen.converged and not detector.user_stopped and result.status != "interrupted":
        if detector.stalled:  # the shared budget ran out with a stalled attempt
            out_of_time = time.perf_counter() - t0 >= term.time_limit_s
            status = SipccStatus.TIME_LIMIT if out_of_time else SipccStatus.MAX_ITERATIONS
            how = "it stalled and the shared " + ("time limit" if out_of_time else "outer-iteration budget") \
                + " was used up"
        else:
            status, how = result.sipcc.status, result.sipcc.reason
        chosen.sipcc = dataclasses.replace(
            chosen.sipcc,
            status=status,
            reason=(f"{len(attempts)} attempt(s), none converged; best iterate from attempt {index}; "
                    f"last attempt: {how}"),
        )
    elif result.status == "interrupted" and chosen is not result:  # Ctrl-C says so, whichever is returned
        chosen.sipcc = dataclasses.replace(
            chosen.sipcc,
            status=SipccStatus.INTERRUPTED,
            reason=(f"interrupted in attempt {len(attempts) - 1}; best iterate from attempt {index} "
                    f"({chosen.sipcc.reason})"),
        )
    chosen.attempts = attempts
    # the settings asked for (each attempt ran on what was left of the shared limits), and the restarts'
    chosen.settings = {**chosen.settings, "sipcc": dataclasses.asdict(settings),
                       "restart": dataclasses.asdict(restart)}
    return chosen
