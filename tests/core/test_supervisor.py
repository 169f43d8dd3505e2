from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivectl.core.supervisor import (
    TRANSITIONS,
    IllegalTransition,
    State,
    Supervisor,
    Trigger,
    mermaid,
)

ROOT = Path(__file__).resolve().parents[2]


def test_start_adapt_distrust_trust() -> None:
    s = Supervisor()
    s.handle(Trigger.START)
    assert s.state is State.ADAPTIVE
    s.handle(Trigger.DISTRUST)
    assert s.state is State.FALLBACK
    s.handle(Trigger.TRUST)
    assert s.state is State.ADAPTIVE


def test_stop_ramps_in_ramp_mode_and_cuts_torque_otherwise() -> None:
    s = Supervisor()
    s.handle(Trigger.START)
    s.handle(Trigger.STOP, {"ramp_mode": True})
    assert s.state is State.STOPPING
    s.handle(Trigger.STOPPED)
    assert s.state is State.SAFE_STOP
    t = Supervisor()
    t.handle(Trigger.START)
    t.handle(Trigger.STOP, {"ramp_mode": False})
    assert t.state is State.SAFE_STOP


def test_an_event_the_table_forbids_raises_and_leaves_the_state() -> None:
    s = Supervisor()
    with pytest.raises(IllegalTransition, match="in state INIT, but got stopped"):
        s.handle(Trigger.STOPPED)
    assert s.state is State.INIT and not s.history


def test_faults_latch_until_a_reset_with_the_cause_gone() -> None:
    s = Supervisor()
    s.handle(Trigger.START)
    s.handle(Trigger.INVALID_FLOOD)
    assert s.state is State.FAULT and s.cause is Trigger.INVALID_FLOOD
    for trigger in (Trigger.START, Trigger.TRUST, Trigger.STOPPED):
        with pytest.raises(IllegalTransition):
            s.handle(trigger)
    with pytest.raises(IllegalTransition, match="guard false"):
        s.handle(Trigger.RESET, {"cause_gone": False})
    assert s.state is State.FAULT
    s.handle(Trigger.RESET, {"cause_gone": True})
    assert s.state is State.INIT and s.cause is None


@given(
    st.lists(
        st.tuples(
            st.sampled_from(list(Trigger)),
            st.fixed_dictionaries({"ramp_mode": st.booleans(), "cause_gone": st.booleans()}),
        ),
        max_size=60,
    )
)
def test_random_event_sequences_follow_the_table(
    events: list[tuple[Trigger, dict[str, bool]]],
) -> None:
    s = Supervisor()
    for trigger, inputs in events:
        before = s.state
        allowed = s.allowed(trigger, inputs)
        try:
            t = s.handle(trigger, inputs)
        except IllegalTransition:
            assert not allowed and s.state is before
            continue
        assert allowed
        assert before in t.sources and t.trigger is trigger and s.state is t.target
        if before is State.FAULT:
            assert trigger is Trigger.RESET and inputs["cause_gone"]  # latched until reset
    for before, trigger, after in s.history:
        assert any(
            t.trigger is trigger and before in t.sources and t.target is after for t in TRANSITIONS
        )


def test_every_state_is_reachable_and_fault_is_left_only_by_reset() -> None:
    targets = {t.target for t in TRANSITIONS} | {State.INIT}
    assert targets == set(State)
    assert {t.trigger for t in TRANSITIONS if State.FAULT in t.sources} == {Trigger.RESET}


def test_the_readme_diagram_is_the_table() -> None:
    readme = (ROOT / "README.md").read_text()
    assert "```mermaid\n" + mermaid() + "\n```" in readme
