"""The four-phase state machine of the trot (thesis Fig. 3.7): phases, diagonal pairs, and
what each leg does in each phase."""

from __future__ import annotations

from quadcosim.params.contract import LEGS, N_LEGS

STANCE_FLRR, FLIGHT_FLRR, STANCE_FRRL, FLIGHT_FRRL = 0, 1, 2, 3
PHASE_NAMES: tuple[str, ...] = ("stanceFLRR", "flightFLRR", "stanceFRRL", "flightFRRL")
N_PHASES = len(PHASE_NAMES)

#: the diagonal pairs, as leg indices into LEGS; pair 0 is FL+RR, pair 1 is FR+RL
PAIRS: tuple[tuple[int, ...], ...] = tuple(
    tuple(LEGS.index(name) for name in pair) for pair in (("FL", "RR"), ("FR", "RL"))
)

#: what a leg does
STANCE, RETRACT, PREPARE = 0, 1, 2

def _roles(phase: int) -> tuple[int, ...]:
    own, other = PAIRS[phase // 2], PAIRS[1 - phase // 2]
    own_role, other_role = (STANCE, RETRACT) if phase % 2 == 0 else (RETRACT, PREPARE)
    roles = [STANCE] * N_LEGS
    for i in own:
        roles[i] = own_role
    for i in other:
        roles[i] = other_role
    return tuple(roles)


#: ROLES[phase][leg]
ROLES: tuple[tuple[int, ...], ...] = tuple(_roles(p) for p in range(N_PHASES))


def stance_pair(phase: int) -> tuple[int, ...]:
    """Legs in stance in a stance phase, or preparing for stance in a flight phase."""
    return PAIRS[phase // 2] if phase % 2 == 0 else PAIRS[1 - phase // 2]
