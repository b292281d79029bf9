"""Fuzz target for scenario files: mutations of every shipped scenario through the loaders the
CLI calls."""


import json
import math
import tempfile
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

from zenswarm.core.errors import ZenswarmError

from .base import INT64, ROOT, Target


# --------------------------------------------------------------------------------- scenario files
#: shipped file -> what the CLI does with it before any process or solver starts
def _scenario(path):
    from zenswarm.core.scenario import load_scenario

    load_scenario(path)


def _leader_follower(path):
    from zenswarm.core.scenario import load_scenario
    from zenswarm.hsi.settings import load_leader_follower

    load_scenario(path)
    load_leader_follower(path)


def _device_path(path):
    from zenswarm.hsi.devices import load_path

    load_path(path)


def _reach(path):
    from zenswarm.reach.scenario import load_problem

    load_problem(path)


def _zvd(path):
    from zenswarm.games.problems import load_zvd_problem

    load_zvd_problem(path).wind_model()


def _relay(path):
    from zenswarm.games.problems import load_relay_evasion_problem

    load_relay_evasion_problem(path)


def _lq(path):
    from zenswarm.control.ddp.systems.lq import load_lq, lq_discrete, lq_problem

    spec = load_lq(path)
    lq_problem(spec, name="fuzz")
    lq_discrete(spec)


SCENARIO_FILES: dict[str, Callable] = {
    "scenarios/coverage.toml": _scenario,
    "scenarios/pursuit_wind.toml": _scenario,
    "scenarios/leader_follower.toml": _leader_follower,
    "scenarios/leader_follower_path.toml": _device_path,
    "scenarios/reach_uniform.toml": _reach,
    "scenarios/reach_vortex.toml": _reach,
    "games/data/zvd_report.toml": _zvd,
    "games/data/relay_fig20.toml": _relay,
    "docs/control_lq_game.toml": _lq,
}

def toml_text(value: Any, top: bool = True) -> str:
    """A TOML document (``top``) or inline value for the parsed data of a file; enough of TOML for
    the mutated files: tables inline, strings as JSON strings (a subset of TOML basic strings)."""
    if top:
        return "".join(f"{toml_text(k, False)} = {toml_text(v, False)}\n" for k, v in value.items())
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        # TOML refuses JSON's surrogate-pair escapes and a raw DEL
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, list):
        return "[" + ", ".join(toml_text(v, False) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_text(k, False)} = {toml_text(v, False)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


TOML_SCALARS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), INT64, st.booleans(), st.text(max_size=10),
                         st.sampled_from([0, -1, 0.0, -1.0, 1e300, 10**9, 10**18, "", "nan"]))
TOML_VALUES = st.recursive(TOML_SCALARS, lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(st.text(min_size=1, max_size=6), inner, max_size=3), max_leaves=8)


def _paths(data, prefix=()) -> list[tuple]:
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else []
    for k, v in items:
        out.append((*prefix, k))
        out += _paths(v, (*prefix, k))
    return out


@st.composite
def scenario_mutations(draw) -> tuple[str, str, str | None]:
    """(file, mutated text, how): a value replaced by any TOML value, a key deleted, an unknown key
    added, an element added to a list, or ('text') characters inserted or cut anywhere."""
    name = draw(st.sampled_from(sorted(SCENARIO_FILES)))
    text = (ROOT / name).read_text()
    if draw(st.integers(0, 5)) == 0:
        i = draw(st.integers(0, len(text)))
        junk = draw(st.text(max_size=4, alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"])))
        return name, text[:i] + junk + text[i + draw(st.integers(0, 3)):], "text"
    data = tomllib.loads(text)
    path = draw(st.sampled_from(_paths(data)))
    parent = data
    for k in path[:-1]:
        parent = parent[k]
    key = path[-1]
    how = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add"]))
    if how == "replace":
        parent[key] = draw(TOML_VALUES)
    elif how == "delete":
        del parent[key]
    elif isinstance(parent, dict):
        key = "unknown_" + draw(st.text(alphabet="abcxyz", min_size=1, max_size=4))
        parent[key] = draw(TOML_SCALARS)
        how = f"unknown {key}"
    else:
        parent.append(draw(TOML_VALUES))
    return name, toml_text(data), how


def check_scenario(case) -> None:
    """The loaders the CLI uses accept the mutated file or raise a ZenswarmError (the CLI prints it
    as one 'error:' line and exits 2). The line names a key of the file (the one at fault may be
    another than the one mutated: a shorter list of positions makes an edge name a missing robot),
    and an unknown key by its name. Any other exception is a traceback (exit 1) and fails."""
    name, text, how = case
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = folder / Path(name).name
        path.write_text(text)
        if name != "scenarios/leader_follower_path.toml":  # the script leader_follower.toml names
            (folder / "leader_follower_path.toml").write_text((ROOT / "scenarios/leader_follower_path.toml").read_text())
        try:
            SCENARIO_FILES[name](path)
        except ZenswarmError as exc:
            message = str(exc)
            assert "\n" not in message, message
            if how.startswith("unknown "):
                assert how.split()[1] in message, message
            elif how != "text":
                keys = {k for p in _paths(tomllib.loads((ROOT / name).read_text())) for k in p if isinstance(k, str)}
                assert any(k in message for k in keys), f"error names no key of the file: {message}"


SCENARIOS = Target("scenario-files", scenario_mutations(), check_scenario)
