"""Config: the preset, files, round-trip and every validation error (SPEC §3–§4)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from uavma import Config, ConfigError
from uavma.cli import main


def test_preset_values() -> None:
    c = Config()
    s, r = c.scenario, c.radio
    assert s.area == (0.0, 300.0, 0.0, 300.0) and s.altitude == 60 and s.slots == 40
    assert s.start == (0.0, 0.0) and s.destination == (280.0, 280.0) and s.max_speed == 35
    assert r.antennas == 5 and r.wavelength == 0.125 and r.array_length == 1.0
    assert r.ref_gain == pytest.approx(1e-4) and r.noise_power_w == pytest.approx(1e-17)
    assert c.uav_power.P0 + c.uav_power.Pi == pytest.approx(168.49)
    assert Config.preset("paper") == c


def test_yaml_round_trip(tmp_path: Path) -> None:
    c = Config.from_dict({"radio": {"antennas": 7, "covertness": 0.05, "steering": "ula"}, "scenario": {"slots": 12}})
    path = tmp_path / "c.yaml"
    c.save(path)
    assert Config.from_file(path) == c
    assert Config.from_file(path).to_dict() == c.to_dict()


def test_toml_file(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('[radio]\nantennas = 4\nmax_power_w = 2.0\n[radio.pathloss_exponent]\nwarden = '
                    '2.5\n[scenario]\nwarden = [250, 50]\n')
    c = Config.from_file(path)
    assert c.radio.antennas == 4 and c.radio.max_power_w == 2.0
    assert c.radio.pathloss_exponent.warden == 2.5 and c.radio.pathloss_exponent.iot == 2.0
    assert c.scenario.warden == (250.0, 50.0)
    assert c.scenario.iot_nodes == Config().scenario.iot_nodes


def test_with_overrides() -> None:
    c = Config().with_overrides({"radio.covertness": 0.2, "reward.w_rate": 3})
    assert c.radio.covertness == 0.2 and c.reward.w_rate == 3.0 and c.radio.antennas == 5


BAD = [({"radio": {"antenas": 5}}, "radio.antenas", "unknown key"), ({"scenery": {}}, "scenery", "unknown key"),
       ({"radio": {"antennas": 18}}, "radio.antennas",
        "(N-1)*lambda/2 = 1.0625 m but array_length L = 1 m; allowed: 1 <= N <= 17"),
       ({"radio": {"antennas": 3, "array_length": 0.1}}, "radio.antennas", "N <= 2"),
       ({"radio": {"covertness": 1.0}}, "radio.covertness", "(0, 1)"),
       ({"radio": {"covertness": 0.0}}, "radio.covertness", "(0, 1)"),
       ({"radio": {"covertness": -0.3}}, "radio.covertness", "(0, 1)"),
       ({"radio": {"max_power_w": 0}}, "radio.max_power_w", "> 0"),
       ({"radio": {"max_power_w": -1}}, "radio.max_power_w", "> 0"),
       ({"scenario": {"warden": [400, 10]}}, "scenario.warden", "inside the area"),
       ({"scenario": {"covert_user": [10, -1]}}, "scenario.covert_user", "inside the area"),
       ({"scenario": {"iot_nodes": [[10, 10], [10, 301]]}}, "scenario.iot_nodes[1]", "inside the area"),
       ({"scenario": {"start": [-5, 0]}}, "scenario.start", "inside the area"),
       ({"scenario": {"destination": [280, 310]}}, "scenario.destination", "inside the area"),
       ({"scenario": {"slots": 0}}, "scenario.slots", ">= 1"), ({"scenario": {"slots": 2.5}}, "scenario.slots",
                                                                "integer"),
       ({"scenario": {"max_speed": -3}}, "scenario.max_speed", "> 0 m/s"),
       ({"uav_power": {"v0": -1}}, "uav_power.v0", "> 0 m/s"), ({"radio": {"max_power_w": "high"}}, "radio.max_power_w",
                                                                "expected a number"),
       ({"scenario": {"altitude": True}}, "scenario.altitude", "expected a number"),
       ({"scenario": {"start": [0, "a"]}}, "scenario.start[1]", "expected a number"),
       ({"radio": {"steering": "upa"}}, "radio.steering", "'paper' or 'ula'"),
       ({"scenario": {"slots": 2}}, "scenario.destination", "can be flown"),]


@pytest.mark.parametrize("data,key,phrase", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_each_bad_value_names_its_key_and_range(data, key, phrase) -> None:
    with pytest.raises(ConfigError) as err:
        Config.from_dict(data)
    message = str(err.value)
    assert message.startswith(key + ":"), message
    assert phrase in message, message


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        Config.from_file(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("radio: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid"):
        Config.from_file(bad)
    top = tmp_path / "top.yaml"
    top.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        Config.from_file(top)


@pytest.mark.parametrize("data,key,phrase", BAD[:4] + BAD[7:8] + BAD[9:10] + BAD[14:15] + BAD[16:17] + BAD[18:19])
def test_cli_turns_config_errors_into_one_line_and_exit_2(tmp_path: Path, data, key, phrase, capsys) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    code = main(["evaluate", "--policy", "random", "--config", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("uavma: error: " + key)
    assert "Traceback" not in err


def test_console_script_exit_code_and_no_traceback(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("radio: {covertness: 2}\n")
    proc = subprocess.run([sys.executable, "-m", "uavma", "evaluate", "--policy", "random", "--config", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "uavma: error: radio.covertness: must be in (0, 1), got 2.0"
    proc = subprocess.run([sys.executable, "-m", "uavma", "evaluate", "--policy", "random", "--set", "radio.antennas=9",
                           "--set", "radio.array_length=0.2"], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.startswith("uavma: error: radio.antennas:")


def test_a_record_made_before_a_key_existed_still_matches_and_another_value_does_not() -> None:
    config = Config().with_overrides({"reward.arrival_bonus": 40})
    stored = config.to_dict()
    del stored["scenario"]["warden_radius_max"]  # as written before the key was added
    assert config.same_as_stored(stored)
    assert not Config().same_as_stored(stored)  # another value of a key the record has
    assert not config.with_overrides({"scenario.warden_radius_max": 5.0}).same_as_stored(stored)  # not the default
    assert not config.same_as_stored({**stored, "removed_section": {}}) and not config.same_as_stored(None)
