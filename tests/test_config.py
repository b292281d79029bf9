import msgspec
import pytest

from zenswarm.core.config import convert_toml_text, load_toml
from zenswarm.core.errors import ScenarioError


class Agents(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    count: int = 1
    seed: int = 0


class Gaussian(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    weight: float = 1.0
    sigma: float = 0.1


class Density(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    gaussian: list[Gaussian] = []


class Scenario(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    agents: Agents = Agents()
    density: Density = Density()


TEXT = """
[agents]
count = 4

[[density.gaussian]]
weight = 1.0

[[density.gaussian]]
sigma = 0.2
{extra}
"""


def test_valid_file_converts():
    s = convert_toml_text(TEXT.format(extra=""), Scenario)
    assert s.agents.count == 4 and [g.sigma for g in s.density.gaussian] == [0.1, 0.2]


def test_unknown_key_in_array_of_tables_names_key_table_and_line():
    with pytest.raises(ScenarioError, match=r"^f.toml:10: unknown key 'sigmaa' in \[density.gaussian\]$"):
        convert_toml_text(TEXT.format(extra="sigmaa = 3"), Scenario, "f.toml")


def test_wrong_type_names_path_and_line():
    with pytest.raises(ScenarioError, match=r"^f.toml:3: agents.count: Expected `int`, got `str`$"):
        convert_toml_text(TEXT.format(extra="").replace("count = 4", 'count = "four"'), Scenario, "f.toml")


def test_unknown_top_level_table():
    with pytest.raises(ScenarioError, match=r"f.toml:2: unknown key 'agentz' in the top level"):
        convert_toml_text("\n[agentz]\ncount = 1\n", Scenario, "f.toml")


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="invalid TOML"):
        convert_toml_text("[agents\n", Scenario)
    with pytest.raises(ScenarioError, match="cannot read scenario file"):
        load_toml(tmp_path / "nope.toml", Scenario)
