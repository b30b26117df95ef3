"""Scripted defender policies: shapes, the rules each one promises, and their strength."""

from __future__ import annotations

from dataclasses import replace as replace_state

import pytest
import torch

from mrpm_cli import rng
from mrpm_cli.config import RewardConfig, SceneConfig, build_config
from mrpm_cli.policies import SCRIPTED, accel_to_action, make_scripted
from mrpm_cli.scene.mrpe import MRPE
from mrpm_cli.scene.rollout import play

torch.set_num_threads(1)

CASES = [SceneConfig(n_def=2, n_int=3), SceneConfig(n_def=3, n_int=5)]


def _run(env, policy, seeds, on_step=None):
    """Play to the end with env.step, calling on_step(state_before, actions, state, events)."""
    state, obs = env.reset(seeds)
    while state.step < env.cfg.n_steps and not bool(state.ended.all()):
        actions = policy(state, obs)
        new, obs, ev = env.step(state, actions)
        if on_step is not None:
            on_step(state, actions, new, ev)
        state = new
    return state


@pytest.mark.parametrize("cfg", CASES, ids=lambda c: c.case)
@pytest.mark.parametrize("name", sorted(SCRIPTED))
def test_shapes_and_range(name, cfg):
    env = MRPE(cfg)
    policy = make_scripted(name, cfg)
    state, obs = env.reset(rng.episode_seeds(0, 6))
    for _ in range(15):
        actions = policy(state, obs)
        assert actions.shape == (6, cfg.n_def, 5)
        assert actions.dtype == state.pos.dtype and actions.device == state.pos.device
        assert bool(((actions >= 0) & (actions <= 1)).all())
        assert bool(torch.isfinite(actions).all())
        assert bool((actions[..., 4] == 0).all())  # "stop" is never used
        state, obs, _ = env.step(state, actions)


def test_accel_to_action_round_trip():
    """SPEC §1: a = a_max (right - left, up - down); any |a| <= a_max comes back exactly."""
    a_max = SceneConfig().def_a_max
    acc = torch.tensor([[[3.0, -2.0], [-4.0, 0.0], [0.0, 0.0], [1.5, 2.5]]])
    act = accel_to_action(acc, a_max)
    assert bool(((act >= 0) & (act <= 1)).all()) and bool((act[..., 4] == 0).all())
    back = a_max * torch.stack([act[..., 3] - act[..., 2], act[..., 0] - act[..., 1]], -1)
    assert torch.allclose(back, acc, atol=1e-6)
    # and the scene itself reproduces it: one step from rest moves by a dt^2
    cfg = SceneConfig(n_def=1, n_int=1)
    env = MRPE(cfg)
    state, _ = env.reset(rng.episode_seeds(0, 1))
    new, _, _ = env.step(state, accel_to_action(torch.tensor([[[3.0, -2.0]]]), a_max))
    assert torch.allclose(new.vel[0, 0], torch.tensor([0.3, -0.2]), atol=1e-5)


def test_unknown_name_raises_keyerror_with_known_names():
    with pytest.raises(KeyError) as err:
        make_scripted("nope", SceneConfig())
    for name in SCRIPTED:
        assert name in str(err.value)


def test_static_never_moves():
    cfg = CASES[1]
    env = MRPE(cfg)
    seeds = rng.episode_seeds(0, 8)
    start, _ = env.reset(seeds)
    moved = []

    def check(before, actions, after, ev):
        moved.append(float((after.pos[:, :cfg.n_def] - start.pos[:, :cfg.n_def]).abs().max()))
        moved.append(float(after.vel[:, :cfg.n_def].abs().max()))

    _run(env, make_scripted("static", cfg), seeds, check)
    assert max(moved) == 0.0


def test_drift_never_exceeds_speed_one():
    cfg = CASES[0]
    env = MRPE(cfg)
    speeds = []

    def check(before, actions, after, ev):
        speeds.append(float(torch.linalg.vector_norm(after.vel[:, :cfg.n_def], dim=-1).max()))

    _run(env, make_scripted("drift", cfg), rng.episode_seeds(0, 16), check)
    assert max(speeds) <= 1.0 + 1e-5
    assert max(speeds) > 0.9  # it does move, at its limit


def test_greedy_intercepts_a_lone_intruder():
    cfg = SceneConfig(n_def=1, n_int=1)
    env = MRPE(cfg)
    seeds = rng.episode_seeds(0, 64)
    sr = {name: float(play(env, make_scripted(name, cfg), seeds, RewardConfig()).success
                      .float().mean()) for name in ("static", "greedy")}
    assert sr["greedy"] >= 0.9
    assert sr["greedy"] >= sr["static"] + 0.5


def test_greedy_hits_a_hand_made_intruder():
    """One defender at the centre, one intruder straight above it, both at rest."""
    cfg = SceneConfig(n_def=1, n_int=1)
    env = MRPE(cfg)
    state, obs = env.reset(rng.episode_seeds(0, 1))
    pos = torch.tensor([[[100.0, 100.0], [100.0, 190.0]]])
    state = replace_state(state, pos=pos)
    policy = make_scripted("greedy", cfg)
    while state.step < cfg.n_steps and not bool(state.ended.all()):
        state, obs, ev = env.step(state, policy(state, obs))
    assert not bool(state.arrived.any())
    assert int(state.n_intercepts[0, 0]) == 1


def test_assign_never_collides_defenders_on_3v5():
    cfg = CASES[1]
    env = MRPE(cfg)
    hits = []
    _run(env, make_scripted("assign", cfg), rng.episode_seeds(0, 200),
         lambda before, actions, after, ev: hits.append(int(ev.def_damaged.sum())))
    assert sum(hits) == 0


def test_assign_beats_greedy_on_2v3():
    cfg = CASES[0]
    env = MRPE(cfg)
    seeds = rng.episode_seeds(0, 200)
    sr = {name: float(play(env, make_scripted(name, cfg), seeds, RewardConfig()).success
                      .float().mean()) for name in ("greedy", "assign")}
    assert sr["assign"] >= sr["greedy"] + 0.3
    assert sr["assign"] >= 0.8


@pytest.mark.parametrize("name", sorted(SCRIPTED))
def test_follows_the_scene_dtype(name):
    cfg = CASES[0]
    env = MRPE(cfg, dtype=torch.float64)
    state, obs = env.reset(rng.episode_seeds(0, 4))
    policy = make_scripted(name, cfg)
    for _ in range(3):
        actions = policy(state, obs)
        assert actions.dtype == torch.float64 and actions.shape == (4, cfg.n_def, 5)
        state, obs, _ = env.step(state, actions)


# assign's episodes as the code before its speed-up played them (commit b9437cc, float64
# scene): per-episode success on held-out seeds 0.., the sum of every action value and the
# sum weighted by position (defender, action) over all steps. A faster assign must fly the
# same episodes.
ASSIGN_REFERENCE = {
    "2v3": (48, "111101001001111111110111111101011111111101111111",
            16616.521195394664, 83931.57208626923),
    "3v5": (24, "111111110111111111111111", 17827.593511873034, 133184.99326220446),
}


@pytest.mark.parametrize("case", sorted(ASSIGN_REFERENCE))
def test_assign_plays_the_committed_episodes(case):
    n, wins, total, weighted = ASSIGN_REFERENCE[case]
    cfg = build_config(case, case=case)
    env = MRPE(cfg.scene, dtype=torch.float64)
    policy = make_scripted("assign", cfg.scene)
    sums = []

    def recorded(state, obs):
        a = policy(state, obs)
        w = torch.arange(1, a[0].numel() + 1, dtype=a.dtype).reshape(a.shape[1:])
        sums.append(torch.stack([a.sum(), (a * w).sum()]))
        return a

    res = play(env, recorded, rng.eval_seeds(0, 0, n), cfg.reward)
    assert "".join("1" if x else "0" for x in res.success.tolist()) == wins
    got = torch.stack(sums).sum(0)
    assert float(got[0]) == pytest.approx(total, rel=1e-9)
    assert float(got[1]) == pytest.approx(weighted, rel=1e-9)
