"""States of the C laws from outside: check_state refuses bad ones, get/set_state round trips."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from claw_cases import LAWS
from test_claw_vectors import RECORDINGS, c_law_at_window_start, load

from quadcosim import params as _params

#: law -> crafted state fields that check_state must refuse, and a word of its message
BAD_FIELDS: dict[str, list[tuple[dict[str, float], str]]] = {
    "standpd": [({"ready": 2}, "ready"), ({"t_prev": math.nan}, "t_prev"),
                ({"pad_": 1}, "padding")],
    "raibert": [({"phase": 99}, "phase = 99"), ({"r0": math.nan}, "r0")],
    "hopper": [({"phase": 99}, "phase = 99"), ({"phase": 3}, "phase = 3"),
               ({"r0": math.nan}, "r0"), ({"z_max": math.inf}, "z_max"),
               ({"has_apex_com": 1, "apex_com": math.nan}, "apex_com"),
               ({"after_liftoff": 2}, "after_liftoff"), ({"stance_time": -1.0}, "stance_time"),
               ({"derived.mass": 5.0}, "derived")],
}


def _recording_of(law: str) -> str:
    return next(n for n in RECORDINGS if str(load(n)["law"]) == law)


@pytest.mark.parametrize("law,fields,word", [(law, f, w) for law, cases in BAD_FIELDS.items()
                                             for f, w in cases])
def test_check_state_refuses_crafted_states(law, fields, word):
    c = c_law_at_window_start(load(_recording_of(law)))
    before = c.get_state()
    with pytest.raises(ValueError, match=word):
        c.set_fields(fields)
    assert c.get_state() == before  # a refused state leaves the law as it was


@pytest.mark.parametrize("law", sorted(LAWS))
def test_check_state_refuses_other_parameters_and_sizes(law):
    """A state carries the parameters it was made with; it must not continue under others."""
    case = LAWS[law]
    p = case.load()
    a = case.c_class(p)
    b = case.c_class(_params.replace(p, {"control.sample_period": 2e-3}))
    with pytest.raises(ValueError, match=r"another value of control\.sample_period"):
        a.set_state(b.get_state())
    with pytest.raises(ValueError, match="bytes, expected"):
        a.set_state(a.get_state()[:-8])


@pytest.mark.parametrize("name", RECORDINGS)
def test_state_round_trip_continues_bit_identically(name):
    rec = load(name)
    if str(rec["law"]) not in LAWS:
        pytest.skip(f"{rec['law']} not ported yet")
    a = c_law_at_window_start(rec)
    n, half = len(rec["t"]), len(rec["t"]) // 2

    def steps(law, ks):
        return np.array([law.step(float(rec["t"][k]), rec["q"][k], rec["dq"][k],
                                  rec["contact"][k], rec["command"][k]) for k in ks])

    steps(a, range(half))
    saved = a.get_state()
    b = copy.deepcopy(a)
    c = pickle.loads(pickle.dumps(a))
    d = LAWS[str(rec["law"])].c_class(a.params)
    d.set_state(saved)
    rest = steps(a, range(half, n))
    for other in (b, c, d):
        assert np.array_equal(steps(other, range(half, n)), rest)
    a.set_state(saved)  # back in time: the same again
    assert np.array_equal(steps(a, range(half, n)), rest)
