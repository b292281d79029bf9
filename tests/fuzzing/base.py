"""What every fuzz target is made of: the ``Target`` record, strategies for arbitrary values, and
the bounded ``campaign`` that benchmarks/fuzz.py runs."""


import re
import time
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Union, get_args, get_origin

from hypothesis import strategies as st

from zenswarm.core import wire

ROOT = Path(__file__).resolve().parents[2]   # the repository (this file: tests/fuzzing/base.py)


@dataclass(frozen=True)
class Target:
    name: str
    strategy: st.SearchStrategy
    check: Callable[[Any], None]


# ---------------------------------------------------------------------------------------- values
INT64 = st.integers(-(2**63), 2**63 - 1)
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, -0.0, 1e6, -1e6, 1e300, -1e300, 1.7e308, 5e-324, 3.5e38]))
INTS = st.one_of(st.integers(-2, 20), st.sampled_from([wire.MAX_ID, wire.MAX_ID + 1, -1, 2**31, 2**63 - 1]),
                 INT64)
SCALARS = st.one_of(FLOATS, INTS, st.text(max_size=12), st.booleans(), st.none())
WILD = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                                        max_size=3), max_leaves=8)


def value_for(t: Any) -> st.SearchStrategy:
    """Values of a wire field's declared type, from the edges of its range and beyond."""
    origin = get_origin(t)
    if origin is Annotated:
        return value_for(get_args(t)[0])
    if origin in (Union, types.UnionType):
        return st.one_of(*(value_for(a) for a in get_args(t)))
    if origin is list:
        return st.lists(value_for(get_args(t)[0]), max_size=6)
    if origin is dict or t is dict:
        return st.dictionaries(st.text(max_size=8), WILD, max_size=4)
    return {float: FLOATS, int: INTS, bool: st.booleans(), str: st.text(max_size=20),
            type(None): st.none()}.get(t, WILD)



# ------------------------------------------------------------------------------------ campaigns
@dataclass
class Outcome:
    name: str
    tried: int = 0
    failures: int = 0
    first_failure: str | None = None
    seconds: float = 0.0
    distinct: dict[str, str] = field(default_factory=dict)  # exception type and message head -> input


def campaign(target_name: str, strategy: st.SearchStrategy, check: Callable[[Any], None], budget_s: float,
             seed: int = 0, batch: int = 200) -> Outcome:
    """Run ``check`` on inputs from ``strategy`` for about ``budget_s`` seconds in batches of
    hypothesis runs (seeds seed, seed + 1, ...); a failing batch counts one failure and records its
    shrunk input (the last input that failed)."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as with_seed

    outcome = Outcome(target_name)
    failing: list[tuple[Any, BaseException]] = []
    start = time.monotonic()

    def run_one(x):
        outcome.tried += 1
        try:
            check(x)
        except Exception as exc:
            failing.append((x, exc))
            raise

    k = seed
    while time.monotonic() - start < budget_s:
        test = settings(max_examples=batch, deadline=None, database=None, phases=[Phase.generate, Phase.shrink],
                        suppress_health_check=list(HealthCheck))(given(strategy)(run_one))
        try:
            with_seed(k)(test)()
        except Exception:  # noqa: BLE001 - the failure is what we count
            outcome.failures += 1
            if failing:
                x, exc = failing[-1]
                text = f"{type(exc).__name__}: {str(exc)[:300]} <- {x!r}"[:1500]
                outcome.first_failure = outcome.first_failure or text
                head = re.sub(r"/tmp/\S+/", "", str(exc))[:60]  # one entry per kind, whatever the temporary folder
                outcome.distinct.setdefault(f"{type(exc).__name__}: {head}", text)
        failing.clear()
        k += 1
    outcome.seconds = time.monotonic() - start
    return outcome
