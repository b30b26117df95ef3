"""Presets, overrides and their validation."""

import pytest

from mrpm_cli.config import (PRESETS_DIR, ConfigError, apply_override, build_config,
                             load_preset, parse_case, to_yaml, from_dict)
import yaml


@pytest.mark.parametrize("name", ["2v3", "3v5", "paper", "smoke"])
def test_every_preset_loads_and_validates(name):
    cfg = build_config(name)
    assert cfg.scene.n_steps == 300
    # the resolved config round-trips through YAML
    assert from_dict(yaml.safe_load(to_yaml(cfg))) == cfg


def test_case_presets_have_their_team_sizes():
    assert build_config("2v3").scene.case == "2v3"
    assert build_config("3v5").scene.case == "3v5"
    assert build_config("paper").train.generations == 3_500_000


def test_case_overrides_team_sizes():
    cfg = build_config("2v3", case="4v7")
    assert (cfg.scene.n_def, cfg.scene.n_int, cfg.scene.obs_dim) == (4, 7, 110)


@pytest.mark.parametrize("case", ["2x3", "0v3", "3v0", "v3", "abc", "2v"])
def test_bad_cases_are_rejected(case):
    with pytest.raises(ConfigError, match="unknown case"):
        parse_case(case)


def test_override_parses_yaml_values():
    cfg = build_config("2v3", overrides=["scene.d_col=3", "reward.variant=ur",
                                         "scene.center=[90, 110]"])
    assert cfg.scene.d_col == 3.0 and cfg.reward.variant == "ur"
    assert cfg.scene.center == (90.0, 110.0)


@pytest.mark.parametrize("override, message", [
    ("scene.nope=1", "unknown key 'scene.nope'"),
    ("nope.d_col=1", "unknown section 'nope'"),
    ("scene.d_col", "section.key=value"),
    ("scene.n_def=two", "must be an integer"),
    ("scene.d_col=[1, 2]", "must be a number"),
    ("scene.def_v_max=-1", "must be positive"),
    ("scene.n_def=0", "at least 1"),
    ("scene.region_radius=150", "outside the arena"),
    ("scene.intruders=smart", "'proposed' or 'random'"),
    ("reward.variant=xyz", "reward.variant must be one of"),
    ("scene.dt=0.07", "whole number"),
    ("net.rel_pos_scale=0", "rel_pos_scale must be positive"),
    ("net.polar_inputs=2", "must be true or false"),
])
def test_bad_overrides_are_rejected(override, message):
    with pytest.raises(ConfigError, match=message):
        build_config("2v3", overrides=[override])


def test_malformed_preset_files(tmp_path):
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("scene: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_preset(bad_yaml)
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("scene:\n  speed: 3\n")
    with pytest.raises(ConfigError, match="unknown key 'scene.speed'"):
        load_preset(unknown)
    not_map = tmp_path / "list.yaml"
    not_map.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_preset(not_map)
    with pytest.raises(ConfigError, match="not found"):
        load_preset(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="unknown preset"):
        load_preset("no-such-preset")


def test_presets_dir_has_the_four_presets():
    assert {p.stem for p in PRESETS_DIR.glob("*.yaml")} >= {"2v3", "3v5", "paper", "smoke"}


def test_a_run_saved_before_a_key_was_removed_loads_while_it_held_it_off():
    from mrpm_cli.config import without_retired

    cfg = build_config("smoke").to_dict()
    old = {**cfg, "net": {**cfg["net"], "prior": "none", "prior_scale": 1.0},
           "maddpg": {**cfg["maddpg"], "demo_episodes": 0, "demo_teacher": "assign",
                      "demo_batch": 64, "bc_weight": 0.0}}
    assert from_dict(without_retired(old)) == build_config("smoke")
    used = {**old, "net": {**old["net"], "prior": "assign"}}
    with pytest.raises(ConfigError, match="net.prior: 'assign' was removed"):
        without_retired(used)
