"""Scenario files: defaults, overrides and one clear error per bad input."""

import tomllib

import pytest

from lightamp.scenarios import ScenarioConfig, ScenarioError, default_path, load_config


def write(tmp_path, text, name="scenario.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_packaged_file_states_the_model_defaults():
    data = tomllib.loads(default_path().read_text(encoding="utf-8"))
    defaults = ScenarioConfig().model_dump()
    for section, values in data.items():
        for key, value in values.items():
            assert defaults[section][key] == value, f"{section}.{key}"
    assert load_config(default_path()).model_dump() == defaults


def test_defaults_are_the_papers():
    c = load_config(None)
    assert (c.lamp.c0, c.lamp.c1, c.lamp.c2) == (5.0, 5.0, 6.0)
    assert (c.lamp.d_min, c.lamp.d_max) == (1.0, 10.0)
    assert c.viewer.fovea == 15.0
    assert c.resolution == (640, 480)          # the V8's per-eye resolution
    assert c.video.duration >= 10 and c.video.fps == 30
    assert c.frame_count == round(c.video.duration * 30)


def test_partial_file_and_overrides(tmp_path):
    p = write(tmp_path, "[lamp]\nc2 = 3.5\n[viewer]\nhmd = \"5dt800\"\n")
    c = load_config(p, {"video.fps": 12, "display": {"width": 400}})
    assert c.lamp.c2 == 3.5 and c.lamp.c0 == 5.0
    assert c.video.fps == 12
    assert c.resolution == (400, 300)          # height follows the 5DT's 4:3 aspect
    assert str(p) in c.source


@pytest.mark.parametrize(("text", "key", "allowed"), [
    ("[lamp]\ncutof = 8.0\n", "lamp.cutof", "cutoff"),
    ("[lamp]\ncutoff = \"wide\"\n", "lamp.cutoff", "(0.0, 90.0]"),
    ("[lamp]\ncutoff = 120.0\n", "lamp.cutoff", "(0.0, 90.0]"),
    ("[video]\nfps = 2.5\n", "video.fps", "an integer"),
    ("[display]\nmode = \"oled\"\n", "display.mode", "'ldr' | 'hdr'"),
    ("[viewer]\nhmd = \"rift\"\n", "viewer.hmd", "quest2"),
    ("[lamp]\nd_min = 20.0\n", "lamp.d_min", "< lamp.d_max"),
    ("[viewer]\nstorey = 7\n", "viewer.storey", "[0, building.storeys - 1 = 3]"),
    ("tempo = 3\n", "tempo", "helicopter, lamp"),
    ("[helicopter]\nclockwise = 1\n", "helicopter.clockwise", "true or false"),
])
def test_bad_values_name_file_key_and_what_is_allowed(tmp_path, text, key, allowed):
    p = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_config(p)
    msg = str(info.value)
    assert str(p) in msg
    assert f"{key}:" in msg
    assert allowed in msg
    assert info.value.key == key
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_number_is_called_that(value):
    with pytest.raises(ScenarioError) as info:
        load_config(None, {"video": {"duration": float(value)}})
    msg = str(info.value)
    assert f"video.duration: must be a finite number (got {float(value)!r})" in msg, msg
    assert "allowed: a number in (0.0, 600.0]" in msg
    assert "less than" not in msg and "greater than" not in msg


def test_malformed_toml_names_the_file_and_line(tmp_path):
    p = write(tmp_path, "[lamp\nc0 = 5\n")
    with pytest.raises(ScenarioError, match=r"malformed TOML.*line 1") as info:
        load_config(p)
    assert str(p) in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_config(tmp_path / "nope.toml")


def test_bad_override_is_named_as_an_override():
    with pytest.raises(ScenarioError, match=r"overrides: video\.fps: .*\[1, 120\]"):
        load_config(None, {"video.fps": 0})


def test_a_byte_order_mark_is_accepted(tmp_path):
    p = tmp_path / "notepad.toml"
    p.write_bytes(b"\xef\xbb\xbf[video]\r\nfps = 12\r\n")
    assert load_config(p).video.fps == 12


def test_deep_nesting_names_the_file(tmp_path):
    p = tmp_path / "deep.toml"
    p.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(ScenarioError, match=r"deep.toml: malformed TOML: nested too deeply"):
        load_config(p)


def test_several_bad_keys_are_counted_on_one_line(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[lamp]\nc9 = 1\ncutoff = 120.0\n[video]\nfps = 'x'\n")
    with pytest.raises(ScenarioError) as err:
        load_config(p)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}: 3 problems: ")
    assert "lamp.c9: unknown key" in msg and "lamp.cutoff" in msg and "video.fps" in msg
