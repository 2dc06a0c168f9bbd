"""The teleop key logic alone (no ROS, no terminal)."""
import pytest

from nabi_bringup.core.teleop import Command, KeyDecoder, KeyTeleop, TeleopLimits
from nabi_model.errors import ConfigError
from nabi_model.names import GAIT_NAMES


def press_all(teleop, keys):
    return [teleop.press(k) for k in keys]


def test_faster_slower_and_stop_step_exactly_and_clamp():
    t = KeyTeleop(TeleopLimits(max_linear_m_s=0.3, linear_step_m_s=0.1))
    press_all(t, "www")
    assert t.command == Command(0.3, 0.0)  # exact: 0.1 + 0.1 + 0.1 lands on the grid
    t.press("w")
    assert t.command.linear_x_m_s == 0.3, "clamped to the limit"
    press_all(t, ["down"] * 7)
    assert t.command.linear_x_m_s == -0.3
    t.press(" ")
    assert t.command == Command()


def test_turning_follows_rep_103_left_is_positive():
    t = KeyTeleop(TeleopLimits(max_angular_rad_s=0.25, angular_step_rad_s=0.1))
    t.press("a")
    assert t.command.angular_z_rad_s == pytest.approx(0.1)
    press_all(t, ["left"] * 5)
    assert t.command.angular_z_rad_s == 0.25
    press_all(t, ["d"] * 10)
    assert t.command.angular_z_rad_s == -0.25
    t.press("x")
    assert t.command == Command()


def test_gait_keys_request_known_gaits_without_moving():
    t = KeyTeleop()
    t.press("w")
    result = t.press("3")
    assert result.gait == "pronk" and result.action == "gait"
    assert t.command.linear_x_m_s == pytest.approx(0.05)
    assert set(t.gait_keys.values()) <= set(GAIT_NAMES)


def test_quit_zeroes_the_command_and_unknown_keys_do_nothing():
    t = KeyTeleop()
    t.press("w")
    assert t.press("z").action == "" and t.command.linear_x_m_s > 0
    assert t.press("ctrl-c").quit and t.command == Command()
    assert KeyTeleop().press("q").quit


def test_help_lists_every_binding():
    text = "\n".join(KeyTeleop().help_lines())
    for word in ("faster", "slower", "turn left", "turn right", "stop", "quit", "pronk", "walk"):
        assert word in text


def test_limits_are_checked():
    with pytest.raises(ConfigError):
        TeleopLimits(max_linear_m_s=-1.0)
    with pytest.raises(ConfigError):
        TeleopLimits(max_linear_m_s=0.1, linear_step_m_s=0.2)
    with pytest.raises(ConfigError, match="already bound"):
        KeyTeleop(gait_keys={"w": "walk"})


def test_decoder_handles_arrows_split_sequences_and_control_keys():
    d = KeyDecoder()
    assert d.feed(b"w\x1b[A\x1b[D ") == ["w", "up", "left", " "]
    assert d.feed(b"\x1b") == []          # maybe the start of a sequence
    assert d.feed(b"[B") == ["down"]      # it was
    assert d.feed(b"\x1b") == [] and d.flush() == ["esc"]  # a lone Esc once input goes quiet
    assert d.feed(b"\x03\x04\x1bOC") == ["ctrl-c", "ctrl-d", "right"]
