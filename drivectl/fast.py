"""The speed tricks of the per-sample path, in one place, each with what it saves.

The per-sample modules are compiled by mypyc (setup.py); these are the spots where the
compiled code is still slow in a way the source cannot show.

- ``new_record(Record, (field, ...))`` builds a NamedTuple without its generated
  Python-level ``__new__`` (which stays interpreted, compiled caller or not): 0.12 us
  less a record (timeit on this machine: 190 ns against 60 ns); the per-sample path
  builds four (Feedback, StepResult, Sample, Handled).
- ``finite(x)``: true when x is neither nan nor an infinity (``x - x`` is nan for both).
  ``math.isfinite`` is not one of mypyc's native primitives (``isnan`` and ``isinf``
  are), so it would be a call into the math module on every sample; this is a native
  call of a one-line function.
- The enum members the per-sample path compares against, as module constants: a
  compiled module reads an enum member as an attribute of a Python class, 0.09 us a
  read (measured, a mypyc-compiled loop: 110 ns against 24 ns for the constant); the
  path reads about ten a sample.
"""

from __future__ import annotations

from drivectl.core.supervisor import Flag, State
from drivectl.protocols.base import DriveStatus

new_record = tuple.__new__

INIT = State.INIT
ADAPTIVE = State.ADAPTIVE
FALLBACK = State.FALLBACK
STOPPING = State.STOPPING
ENABLED = DriveStatus.ENABLED
FAULTED = DriveStatus.FAULTED
RESIDUAL = int(Flag.RESIDUAL)
BOUND_CONTACT = int(Flag.BOUND_CONTACT)
SATURATION_FREEZE = int(Flag.SATURATION_FREEZE)


def finite(x: float) -> bool:
    return x - x == 0.0
