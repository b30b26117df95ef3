"""The PettingZoo wrapper (mrpm_cli/pettingzoo.py): API, seeding, agents leaving, rewards."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

pytest.importorskip("pettingzoo")

from pettingzoo.test import parallel_api_test  # noqa: E402

from mrpm_cli import rng  # noqa: E402
from mrpm_cli.config import build_config  # noqa: E402
from mrpm_cli.policies.intercept import accel_to_action  # noqa: E402
from mrpm_cli.pettingzoo import MRPEParallelEnv, parallel_env  # noqa: E402
from mrpm_cli.rewards import variant_reward  # noqa: E402
from mrpm_cli.scene.rollout import play  # noqa: E402


@pytest.mark.parametrize("case", ["2v3", "3v5"])
def test_parallel_api(case):
    env = parallel_env(case=case, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the API test only warns about wrong agent sets
        parallel_api_test(env, num_cycles=300)
    n_def, n_int = map(int, case.split("v"))
    assert env.possible_agents == [f"defender_{i}" for i in range(n_def)]
    assert env.observation_space("defender_0").shape == (10 * (n_def + n_int),)
    assert env.action_space("defender_0").shape == (5,)


def run_episode(env, actions_seed=0, reset_seed=None):
    """Random actions from a seeded generator; returns the observations and rewards."""
    gen = np.random.default_rng(actions_seed)
    obs, _ = env.reset(seed=reset_seed)
    record = [np.concatenate([obs[a] for a in env.agents])]
    rewards = []
    while env.agents:
        acts = {a: gen.random(5, dtype=np.float32) for a in env.agents}
        obs, rew, _, _, _ = env.step(acts)
        record.append(np.concatenate(list(obs.values())))
        rewards.append(list(rew.values()))
    return record, rewards


def same(a, b):
    return len(a) == len(b) and all(np.array_equal(np.asarray(x), np.asarray(y))
                                    for x, y in zip(a, b))


def test_seeding_is_deterministic_and_resets_differ():
    first = run_episode(parallel_env(seed=7))
    again = run_episode(parallel_env(seed=7))
    assert same(first[0], again[0]) and same(first[1], again[1])
    env = parallel_env(seed=7)
    run_episode(env)
    second = run_episode(env)  # the next reset plays the next episode
    assert not same(first[0][:1], second[0][:1])
    assert same(run_episode(parallel_env(seed=123), reset_seed=7)[0], first[0])
    assert same(run_episode(env, reset_seed=7)[0], first[0])


def collide_01(state, obs):
    """Defenders 0 and 1 accelerate at each other; the others stand still."""
    pos = state.pos  # (B, N, 2)
    acc = torch.zeros(pos.shape[0], 3, 2, dtype=pos.dtype)
    gap = pos[:, 1] - pos[:, 0]
    acc[:, 0] = gap
    acc[:, 1] = -gap
    acc = acc / torch.linalg.vector_norm(acc, dim=-1, keepdim=True).clamp(min=1e-9) * 4.0
    return accel_to_action(acc, 4.0)


def play_pz(env, policy):
    """One episode of ``policy`` (a batched scene policy) through the PettingZoo API."""
    obs, _ = env.reset()
    delivered = {a: [] for a in env.possible_agents}
    hindsight, left_at, infos_end = {}, {}, {}
    while env.agents:
        o = torch.from_numpy(np.stack([obs[a] for a in env.possible_agents
                                       if a in obs]))[None]
        act = policy(env.scene_state, o)[0].numpy()
        live = env.agents[:]
        obs, rew, term, trunc, infos = env.step(
            {a: act[env.possible_agents.index(a)] for a in live})
        for a in live:
            delivered[a].append(rew[a])
            if term[a] or trunc[a]:
                hindsight[a] = infos[a]["hindsight_rewards"]
                left_at[a] = infos[a]["step"]
                infos_end[a] = infos[a]
                assert a not in env.agents
    return delivered, hindsight, left_at, infos_end


@pytest.mark.parametrize("variant", ["full", "u", "ur", "uc"])
def test_damaged_defenders_leave_and_rewards_match_rollouts(variant):
    env = parallel_env(case="3v5", seed=11, reward=variant)
    delivered, hindsight, left_at, infos = play_pz(env, collide_01)
    # Two defenders crash (into each other or the third) and leave in that step; the one
    # left plays on to the episode's end.
    damaged = [a for a in env.possible_agents if infos[a]["damaged"]]
    alive = [a for a in env.possible_agents if not infos[a]["damaged"]]
    assert len(damaged) == 2 and len(alive) == 1
    assert left_at[damaged[0]] == left_at[damaged[1]] < left_at[alive[0]] <= 300

    ref = play(env.scene, collide_01, rng.train_seeds(11, 0, 1), env.cfg.reward,
               keep_terms=True)
    want = variant_reward(ref.terms, variant)[0]  # (K, n_def)
    revised = ref.terms.revised[0]
    for i, a in enumerate(env.possible_agents):
        k = left_at[a]
        assert len(delivered[a]) == len(hindsight[a]) == k
        np.testing.assert_allclose(hindsight[a], want[:k, i].numpy(), rtol=1e-5, atol=1e-5)
        assert float(want[k:, i].abs().sum()) == 0.0  # nothing after it left
        per_step = want[:k, i] - (revised[:k, i] if variant in ("full", "ur") else 0)
        np.testing.assert_allclose(delivered[a], per_step.numpy(), rtol=1e-5, atol=1e-5)
        if variant in ("u", "uc"):  # exact per step
            np.testing.assert_allclose(delivered[a], hindsight[a], rtol=1e-6, atol=1e-6)
    end = infos[alive[0]]
    assert end["success"] is False
    assert end["team_reward_full"] == pytest.approx(float(ref.team_reward_full[0]), rel=1e-5)


def test_episode_ends_by_T_with_truncation():
    # Random intruders against defenders that stand still essentially never arrive.
    cfg = build_config(case="2v3", overrides=["scene.intruders=random"])
    env = MRPEParallelEnv(cfg, seed=0)
    env.reset()
    steps = 0
    while env.agents:
        _, _, term, trunc, infos = env.step({a: np.zeros(5, np.float32) for a in env.agents})
        steps += 1
        assert steps <= 300
    assert steps == 300 and infos["defender_0"]["intruders_running"] > 0  # this seed
    assert all(trunc.values()) and not any(term.values())
    assert infos["defender_0"]["success"] is False
    assert len(infos["defender_0"]["hindsight_rewards"]) == 300
    assert env.step({}) == ({}, {}, {}, {}, {})


def test_episode_ends_when_every_intruder_is_done():
    env = parallel_env(case="2v3", seed=3)
    env.reset()
    while env.agents:
        _, _, term, trunc, infos = env.step({a: np.zeros(5, np.float32) for a in env.agents})
    info = infos["defender_0"]
    assert info["step"] <= 300 and info["intruders_running"] == 0
    assert all(term.values()) and not any(trunc.values())
    assert info["intruders_arrived"] + info["intruders_damaged"] == 3
    assert info["completion_time"] == pytest.approx(info["step"] * 0.1)


def test_render_mode_and_bad_actions():
    with pytest.raises(ValueError):
        MRPEParallelEnv(build_config(case="2v3"), render_mode="human")
    env = parallel_env(seed=0)
    env.reset()
    with pytest.raises(ValueError, match="defender_1"):
        env.step({"defender_0": np.zeros(5, np.float32)})
