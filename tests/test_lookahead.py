"""``lookahead`` (policies/lookahead.py): it flies the first variant that wins in
simulation, wins every episode any of its variants wins, keeps simulated noise apart
from the episode's, and labels states with its decision; and the settings files."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from mrpm_cli import rng
from mrpm_cli.config import ConfigError, RewardConfig, SceneConfig, build_config
from mrpm_cli.policies.assign import Assign
from mrpm_cli.policies.lookahead import Lookahead, simulation_seeds
from mrpm_cli.policies.settings import load_settings
from mrpm_cli.scene import mrpe as mrpe_module
from mrpm_cli.scene.mrpe import MRPE
from mrpm_cli.scene.rollout import play

torch.set_num_threads(1)

# A variant that cannot win below: its separation term, with avoid_dist beyond the arena,
# pushes two defenders apart with all of a_max, whatever else they want.
REPEL = {"avoid_dist": 1000.0, "avoid_gain": 10.0}
# Two settings that win some 2v3 episodes assign's defaults lose (benchmarks/cover.py).
OTHERS = [{"slack_cap": 16.0, "makespan_weight": 0.1, "total_weight": 0.1, "keep_bonus": 1.0,
           "hold_radii": [40.0]}, {"hold_radii": []}]


def _hand_built(cfg: SceneConfig, def_xy, int_xy):
    """A state at rest with the agents where the lists say, relative to the centre."""
    env = MRPE(cfg)
    state, obs = env.reset(rng.episode_seeds(0, 1))
    c = torch.tensor(cfg.center)
    pos = (c + torch.tensor(def_xy + int_xy, dtype=torch.float32))[None]
    state = replace(state, pos=pos, vel=torch.zeros_like(pos))
    return env, state, obs


def test_hand_built_picks_the_winning_variant():
    """2v2, the defenders 5 m north and south of the centre, the intruders 80 m east and
    west: the repelling first variant drives the defenders apart, north and south, and
    lets both intruders in; assign's defaults send one defender east and one west and win.
    lookahead flies the second and wins."""
    cfg = SceneConfig(n_def=2, n_int=2)
    env, state, obs = _hand_built(cfg, [[0.0, 5.0], [0.0, -5.0]], [[80.0, 0.0], [-80.0, 0.0]])
    alone = [bool(play(env, Assign(cfg, **v), None, RewardConfig(), start=(state, obs))
                  .success[0]) for v in (REPEL, {})]
    assert alone == [False, True]
    look = Lookahead(cfg, [REPEL, {}])
    res = play(env, look, None, RewardConfig(), start=(state, obs))
    assert bool(res.success[0])
    assert look.last_choice.tolist() == [1]
    label = look.label(state)
    assert label.variant.tolist() == [1] and label.wins.tolist() == [True]


def test_wins_every_episode_any_variant_wins():
    cfg = build_config("2v3")
    env = MRPE(cfg.scene)
    seeds = rng.train_seeds(0, 0, 300)
    variants = [{}] + OTHERS
    alone = torch.stack([play(env, Assign(cfg.scene, **v), seeds, RewardConfig(),
                              compact=True).success for v in variants])
    look = Lookahead(cfg.scene, variants)
    res = play(env, look, seeds, RewardConfig(), compact=True)
    assert torch.equal(res.success, alone.any(0))
    # where the default lost and another variant won, lookahead flew that one
    rescued = ~alone[0] & alone.any(0)
    assert int(rescued.sum()) >= 3
    choice = Lookahead(cfg.scene, variants)
    state, _ = env.reset(seeds)
    picked = choice.label(state).variant
    assert bool((picked[~alone[0]][alone[1:, ~alone[0]].any(0)] > 0).all())
    assert bool((picked[alone[0]] == 0).all())
    # re-planning keeps what it was flying where that still wins: never worse
    replanning = play(env, Lookahead(cfg.scene, variants, replan_every=40), seeds,
                      RewardConfig(), compact=True)
    assert bool((replanning.success | ~alone.any(0)).all())


def test_compaction_keeps_assign_memory():
    """keep_bonus reads the last step's targets per episode seed: a batch that drops its
    finished episodes flies as the full one."""
    cfg = SceneConfig()
    env = MRPE(cfg)
    seeds = rng.episode_seeds(0, 64)
    runs = [play(env, Assign(cfg, keep_bonus=1.0), seeds, RewardConfig(), compact=c)
            for c in (False, True)]
    assert torch.equal(runs[0].success, runs[1].success)
    assert torch.equal(runs[0].completion_time, runs[1].completion_time)


def test_random_intruders_simulate_other_noise(monkeypatch):
    cfg = SceneConfig(intruders="random")
    env = MRPE(cfg)
    seen: list[torch.Tensor] = []
    real = mrpe_module.random_accel

    def spy(seeds, step, scene_cfg, dtype):
        seen.append(seeds.clone())
        return real(seeds, step, scene_cfg, dtype)

    monkeypatch.setattr(mrpe_module, "random_accel", spy)
    seeds = rng.train_seeds(0, 0, 16)
    state, obs = env.reset(seeds)
    look = Lookahead(cfg, [{}, {"hold_radii": []}])
    look(state, obs)  # plans: simulates both variants to the episodes' end
    simulated = torch.cat(seen)
    assert simulated.numel() > 0
    assert not bool(torch.isin(simulated, seeds).any())
    assert bool(torch.isin(simulated, simulation_seeds(seeds)).all())


def test_label_hand_built_2v2():
    """Each defender 10 m from the centre toward its own intruder 80 m out, at rest:
    defender 0 goes for intruder 0 (east) and defender 1 for intruder 1 (west), each
    accelerating straight at it with all of a_max (velocity control from rest asks for
    more than a_max), whichever mode it chose."""
    cfg = SceneConfig(n_def=2, n_int=2)
    _, state, _ = _hand_built(cfg, [[10.0, 0.0], [-10.0, 0.0]], [[80.0, 0.0], [-80.0, 0.0]])
    label = Lookahead(cfg, [{}]).label(state)
    d = label.decision
    assert label.variant.tolist() == [0] and label.wins.tolist() == [True]
    assert d.target.tolist() == [[0, 1]]
    assert set(d.hold_radius.flatten().tolist()) <= {0.0, 25.0, 40.0, 55.0}
    assert torch.allclose(d.accel, torch.tensor([[[4.0, 0.0], [-4.0, 0.0]]]), atol=1e-4)


def test_label_on_another_policys_states():
    """States from 40 steps of greedy: the label's variant, played from there, wins
    exactly where the label says, and its first action is the label's acceleration."""
    cfg = build_config("2v3")
    env = MRPE(cfg.scene)
    from mrpm_cli.policies import make_scripted

    greedy = make_scripted("greedy", cfg.scene)
    state, obs = env.reset(rng.train_seeds(0, 1000, 48))
    for _ in range(40):
        state, obs, _ = env.step(state, greedy(state, obs))
    going = (~state.ended).nonzero()[:, 0]
    from mrpm_cli.scene.mrpe import select_episodes

    state, obs = select_episodes(state, going), obs[going]
    variants = [{}] + OTHERS
    look = Lookahead(cfg.scene, variants)
    label = look.label(state)
    d = label.decision
    irun = state.running[:, cfg.scene.n_def:]
    has = d.target >= 0
    assert bool(irun.gather(1, d.target.clamp(min=0))[has].all())
    assert bool((d.accel.norm(dim=-1) <= cfg.scene.def_a_max + 1e-4).all())
    for v in range(len(variants)):
        rows = (label.variant == v).nonzero()[:, 0]
        if rows.numel() == 0:
            continue
        part = select_episodes(state, rows)
        policy = Assign(cfg.scene, **look.settings[v])
        assert torch.allclose(policy.decide(part).accel, d.accel[rows])
        won = play(env, Assign(cfg.scene, **look.settings[v]), None, RewardConfig(),
                   start=(part, obs[rows])).success
        assert torch.equal(won, label.wins[rows])


def test_settings_files_are_checked(tmp_path):
    cfg = build_config("2v3")
    settings = load_settings(cfg)
    assert settings["lookahead"]["variants"] and isinstance(settings["assign"], dict)
    for text, message in [("assign: {slack: 1}", "unknown assign setting"),
                          ("assign: {slack_cap: fast}", "must be a number"),
                          ("lookahead: {variants: [{hold_radii: [a]}]}", "list of numbers"),
                          ("lookahead: {variants: 3}", "list of mappings"),
                          ("other: 1", "keys assign and lookahead"),
                          ("assign: [", "not valid YAML")]:
        path = tmp_path / "s.yaml"
        path.write_text(text)
        bad = build_config("2v3", overrides=[f"scripted.settings={path}"])
        with pytest.raises(ConfigError, match=message):
            load_settings(bad)
    with pytest.raises(ConfigError, match="no such file"):
        load_settings(build_config("2v3", overrides=["scripted.settings=/nonexistent.yaml"]))


def test_cli_refuses_bad_settings_in_one_line(tmp_path, capsys):
    """A bad variant setting: one line, exit 2, nothing written; lookahead plays through
    evaluate, compare and diagnose like every scripted defender."""
    from mrpm_cli.cli.app import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("lookahead: {variants: [{}, {slack_capp: 3}]}")
    for argv in (["evaluate", "--baseline", "lookahead", "--case", "2v3", "-n", "4"],
                 ["compare", "--case", "2v3", "--methods", "lookahead", "--seeds", "1"],
                 ["diagnose", "failures", "--baseline", "lookahead", "--case", "2v3"]):
        out = tmp_path / "out"
        code = main(argv + ["--set", f"scripted.settings={bad}", "--out", str(out)]
                    if argv[0] != "diagnose" else argv + ["--set", f"scripted.settings={bad}"])
        _, err = capsys.readouterr()
        assert code == 2, err
        assert err.count("\n") == 1 and "slack_capp" in err
        assert not out.exists()
    assert main(["evaluate", "--baseline", "lookahead", "--case", "1v1", "-n", "4", "-q",
                 "--out", str(tmp_path / "ok")]) == 0
    assert (tmp_path / "ok" / "eval.h5").is_file()


def test_fly_is_assigns_controller_for_its_own_choice():
    """``Assign.fly`` on the targets and hold radii ``decide`` chose gives decide's
    acceleration (one approach speed, as the defaults): the controller alone, the one a
    plan-level action flies."""
    cfg = build_config("2v3").scene
    env = MRPE(cfg)
    policy = Assign(cfg)
    state, obs = env.reset(rng.train_seeds(0, 0, 32))
    for _ in range(30):
        d = policy.decide(state)
        flown = Assign(cfg).fly(state, d.target, d.hold_radius)
        assert torch.equal(flown.accel, d.accel) and torch.equal(flown.target, d.target)
        state, obs, _ = env.step(state, policy(state, obs))
