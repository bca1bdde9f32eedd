"""The loop's departures from the paper's Algorithm 1, one module each (see base.py's hooks)."""

from sipcc_drake.sipcc.parts.base import Iterate, LoopContext, LoopPart, StepOutcome
from sipcc_drake.sipcc.parts.contact_approach import ContactApproach
from sipcc_drake.sipcc.parts.elastic_complementarity import ElasticComplementarity
from sipcc_drake.sipcc.parts.force_polish import ForcePolish
from sipcc_drake.sipcc.parts.force_support import ForceSupport
from sipcc_drake.sipcc.parts.full_step_queue import FullStepQueue
from sipcc_drake.sipcc.parts.guards import Guards
from sipcc_drake.sipcc.parts.refinement import Refinement
from sipcc_drake.sipcc.settings import SipccSettings


def loop_parts(settings: SipccSettings) -> list[LoopPart]:
    """The enabled parts, fresh (parts keep state over one run), in the order the loop calls
    them: on acceptance the forces are cleaned, then polished, then x is refined, and last a
    stalled iterate apart from contact is replaced by its approach step."""
    candidates = [
        (settings.guards.enabled, lambda: Guards(settings.guards)),
        (settings.elastic_complementarity.enabled,
         lambda: ElasticComplementarity(settings.elastic_complementarity)),
        (settings.full_step_queue.enabled, lambda: FullStepQueue(settings.full_step_queue)),
        (settings.force_support.enabled, lambda: ForceSupport(settings.force_support)),
        (settings.polish.enabled, lambda: ForcePolish(settings.polish)),
        (settings.refinement.enabled, lambda: Refinement(settings.refinement)),
        (settings.contact_approach.enabled, lambda: ContactApproach(settings.contact_approach)),
    ]
    return [make() for enabled, make in candidates if enabled]


__all__ = [
    "ContactApproach",
    "ElasticComplementarity",
    "ForcePolish",
    "ForceSupport",
    "FullStepQueue",
    "Guards",
    "Iterate",
    "LoopContext",
    "LoopPart",
    "Refinement",
    "StepOutcome",
    "loop_parts",
]
