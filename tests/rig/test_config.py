"""The rig file: the built-in and lab rigs load, and every mistake is reported at once."""

from pathlib import Path

import pytest

from rig.config import BUILTIN_SIM_RIG, RigConfig, load_rig, parse_rig
from rig.errors import ConfigError
from trajectories import Pose

LAB_RIG = Path(__file__).resolve().parents[2] / "rigs" / "lab.toml"


def device_kinds(config: RigConfig) -> list[str]:
    return [
        config.arm.kind,
        config.board.kind,
        config.loadcell.kind,
        config.camera.kind,
        config.outputs.valve.kind,
        config.outputs.magnet.kind,
    ]


def problems_of(text: str, tmp_path: Path) -> list[str]:
    """The problem lines of the ConfigError that loading `text` raises."""
    path = tmp_path / "rig.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        load_rig(path)
    message = str(caught.value)
    assert message.startswith(f"{path} has ")
    return [line.strip() for line in message.splitlines()[1:]]


def test_the_built_in_sim_rig_loads():
    config, source = load_rig(None)

    assert source == BUILTIN_SIM_RIG
    assert config.name == "sim"
    assert config.is_simulated
    assert set(device_kinds(config)) == {"sim"}
    assert config.motion.home.to_pose() == Pose(350.0, 0.0, 250.0)
    assert config.outputs.magnet.safe_state == "engaged"
    assert config.outputs.valve.safe_state == "released"
    # sections it leaves out take their defaults
    assert config.pull.dx_mm == -180.0
    assert config.recording.compression == "lz4"


def test_the_lab_rig_loads():
    config, source = load_rig(LAB_RIG)

    assert source == str(LAB_RIG)
    assert config.name == "lab"
    assert not config.is_simulated
    assert device_kinds(config) == [
        "xarm",
        "arduino",
        "board_adc",
        "opencv",
        "xarm_controller_gpio",
        "xarm_controller_gpio",
    ]
    assert config.arm.ip == "192.168.1.200"
    assert config.board.baud == 500_000
    assert (config.outputs.valve.pin, config.outputs.magnet.pin) == (0, 1)
    workspace = config.workspace.to_workspace()
    assert workspace.z_mm == (180.0, 320.0)
    assert workspace.max_speed_mm_s == 80.0
    ranges = config.pull.to_ranges()
    assert ranges.dy_mm == (-40.0, 40.0)
    assert ranges.speed_mm_s == (15.0, 25.0)


def test_the_lab_rig_simulated_keeps_motion_and_limits_with_every_device_sim():
    lab, _ = load_rig(LAB_RIG)
    sim = lab.simulated()

    assert sim.is_simulated
    assert set(device_kinds(sim)) == {"sim"}
    assert sim.motion == lab.motion
    assert sim.motion.home.to_pose() == lab.motion.home.to_pose()
    assert sim.workspace == lab.workspace
    assert sim.pull == lab.pull
    assert sim.trial == lab.trial
    assert sim.board.rate_hz == lab.board.rate_hz
    assert sim.outputs.valve.safe_state == lab.outputs.valve.safe_state
    assert sim.outputs.magnet.safe_state == lab.outputs.magnet.safe_state
    # the original is left as it was
    assert lab.arm.kind == "xarm"


def test_a_file_with_several_mistakes_lists_every_one_with_its_key_and_a_hint(tmp_path):
    text = LAB_RIG.read_text()
    for old, new in [
        ("collision_sensitivity = 3", "colision_sensitivity = 3"),  # near-miss name
        ('ip = "192.168.1.200"', ""),  # required key removed
        ('kind = "opencv"', 'kind = "webcam"'),  # unknown backend
        ("y_mm = [-120.0, 120.0]", "y_mm = [120.0, -120.0]"),  # reversed range
    ]:
        assert old in text
        text = text.replace(old, new)

    problems = problems_of(text, tmp_path)

    assert len(problems) == 4, problems
    assert (
        "arm.colision_sensitivity: unknown key (did you mean 'collision_sensitivity'?)" in problems
    )
    assert any(p.startswith("arm.ip: missing") and "add it" in p for p in problems)
    assert any(
        p.startswith("camera.kind: unknown kind 'webcam'") and "'sim', 'opencv'" in p
        for p in problems
    )
    assert any(
        p.startswith("workspace.y_mm: ") and "must be [low, high], got [120.0, -120.0]" in p
        for p in problems
    )


def test_the_error_says_how_many_problems_it_found(tmp_path):
    text = LAB_RIG.read_text().replace("[trial]", "[trials]")
    path = tmp_path / "rig.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"has 1 problem:\n  trials: unknown key"):
        load_rig(path)


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (
            "baud = 500000",
            "baudrate = 500000",
            "board.baudrate: unknown key (did you mean 'baud'?)",
        ),
        ("[trial]", "[trials]", "trials: unknown key (did you mean 'trial'?)"),
        (
            "max_speed_mm_s = 80.0",
            "max_speed_mms = 80.0\nmax_speed_mm_s = 80.0",
            "workspace.max_speed_mms: unknown key (did you mean 'max_speed_mm_s'?)",
        ),
    ],
    ids=["device-of-a-kind", "top-level", "section"],
)
def test_a_misspelt_key_gets_a_did_you_mean(tmp_path, old, new, expected):
    problems = problems_of(LAB_RIG.read_text().replace(old, new), tmp_path)
    assert problems == [expected]


def test_a_misspelt_output_key_is_reported_with_the_missing_one(tmp_path):
    problems = problems_of(LAB_RIG.read_text().replace("pin = 0", "pn = 0"), tmp_path)
    assert sorted(problems) == [
        "outputs.valve.pin: missing; add it to the rig file (see rigs/lab.toml for an example)",
        "outputs.valve.pn: unknown key (did you mean 'pin'?)",
    ]


def test_a_reversed_pull_range_is_rejected(tmp_path):
    text = LAB_RIG.read_text().replace("dy_mm = [-40.0, 40.0]", "dy_mm = [40.0, -40.0]")
    problems = problems_of(text, tmp_path)
    assert len(problems) == 1
    assert problems[0].startswith("pull.dy_mm: ")
    assert "must be [low, high], got [40.0, -40.0]" in problems[0]


def test_a_reversed_range_is_reported_at_its_own_key_path(tmp_path):
    text = LAB_RIG.read_text().replace("y_mm = [-120.0, 120.0]", "y_mm = [120.0, -120.0]")
    problems = problems_of(text, tmp_path)
    assert len(problems) == 1
    assert problems[0].startswith("workspace.y_mm: ")
    assert "max_speed_mm_s" not in problems[0]


def test_a_misspelt_key_in_the_sim_section_keeps_its_section(tmp_path):
    text = LAB_RIG.read_text() + "\n[sim]\ntomato_diamter_mm = [20.0, 30.0]\n"
    problems = problems_of(text, tmp_path)
    assert problems == ["sim.tomato_diamter_mm: unknown key (did you mean 'tomato_diameter_mm'?)"]


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "lab"\n[arm\nkind = "sim"\n')
    with pytest.raises(ConfigError, match="is not valid TOML") as caught:
        load_rig(path)
    assert str(path) in str(caught.value)


def test_a_missing_file_is_a_config_error_naming_it(tmp_path):
    path = tmp_path / "no-such-rig.toml"
    with pytest.raises(ConfigError, match="cannot read rig file") as caught:
        load_rig(path)
    assert str(path) in str(caught.value)


def test_parse_rig_names_its_source():
    with pytest.raises(ConfigError, match=r"^from the console has 1 problem"):
        parse_rig('name = "x"\nextra = 1\n' + _minimal_sections(), "from the console")


def _minimal_sections() -> str:
    devices = "\n".join(
        f'[{name}]\nkind = "sim"\n'
        for name in ("arm", "board", "loadcell", "camera", "outputs.valve", "outputs.magnet")
    )
    return (
        devices
        + "[motion]\nhome = { x = 350.0, y = 0.0, z = 250.0 }\n"
        + "[workspace]\nx_mm = [0, 1]\ny_mm = [0, 1]\nz_mm = [0, 1]\n"
        + "max_speed_mm_s = 1\nmax_acceleration_mm_s2 = 1\n"
    )


def test_a_minimal_rig_file_takes_the_defaults():
    config = parse_rig('name = "tiny"\n' + _minimal_sections(), "tiny")
    assert config.is_simulated
    assert config.trial.close_s == 0.6
    assert config.motion.home.to_pose().orientation == (180.0, 0.0, 0.0)
