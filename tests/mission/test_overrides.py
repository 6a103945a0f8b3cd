"""``securezone run --set KEY=VALUE``: scenario keys from the command line."""

from __future__ import annotations

import pytest

from securezone.cli import main
from securezone.errors import InputError
from securezone.mission.overrides import override
from securezone.mission.scenario import resolve_scenario


def test_override_sets_nested_keys_and_validates():
    sc = resolve_scenario("biscay-quick")
    new = override(sc, ["robots=40", "robot.speed_max_mps=1.5", "duration_s=2 h", "smoother=false"])
    assert new.robots == 40 and new.robot.speed_max_mps == 1.5
    assert new.duration_s == 7200.0 and new.smoother is False
    assert sc.robots != 40  # the scenario given is not changed
    assert override(sc, []) is sc


@pytest.mark.parametrize("assignment, message", [
    ("robotz=3", "unknown scenario key 'robotz'"),
    ("robots=abc", "robots"),
    ("robots", "expected KEY=VALUE"),
    ("robot.speed=2", "unknown scenario key 'robot.speed'"),
])
def test_override_refuses_bad_keys_and_values(assignment, message):
    with pytest.raises(InputError, match="--set") as e:
        override(resolve_scenario("biscay-quick"), [assignment])
    assert message in str(e.value)


def test_run_set_is_checked_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "biscay-quick", "--set", "range_m=-5", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("securezone: error: --set range_m=-5") and "\n" not in err
    assert not out.exists()
