"""The batched MRPE (float64) against the one-episode reference of tests/reference.py.

Actions: a fixed torch generator drives three kinds of defenders (uniform random,
noisy pursuit of the nearest intruder, noisy constant heading toward a wall), so that
interceptions, defender collisions, arrivals and walls all occur in the compared runs.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mrpm_cli.config import RewardConfig, SceneConfig
from mrpm_cli.rewards import variant_reward
from mrpm_cli.scene import MRPE
from mrpm_cli.scene.rollout import play

from reference import VARIANT_TERMS, RefEpisode

DT = torch.float64
CASES = {"2v3": (2, 3), "3v5": (3, 5), "4v1": (4, 1)}  # 4v1: so that successes occur too
N_SEEDS = 16
SEED0 = 4242


def _scene(case: str) -> SceneConfig:
    nd, ni = CASES[case]
    return SceneConfig(n_def=nd, n_int=ni)


def make_actions(env: MRPE, state, gen: torch.Generator, headings: torch.Tensor) -> torch.Tensor:
    """(B, n_def, 5) actions in [0, 1]; episode b's kind is b % 3."""
    b, nd = state.pos.shape[0], env.n_def
    noise = torch.rand(b, nd, 5, generator=gen, dtype=DT)
    # pursuit direction of the nearest running intruder
    d = state.pos[:, nd:][:, None] - state.pos[:, :nd][:, :, None]  # (B, nd, M, 2)
    dist = torch.linalg.vector_norm(d, dim=-1)
    dist = torch.where(state.running[:, None, nd:], dist, torch.full_like(dist, torch.inf))
    j = dist.argmin(-1)
    chase = d.gather(2, j[..., None, None].expand(-1, -1, 1, 2))[:, :, 0]
    chase = chase / torch.linalg.vector_norm(chase, dim=-1, keepdim=True).clamp(min=1e-9)

    def to_action(u: torch.Tensor) -> torch.Tensor:
        ux, uy = u[..., 0], u[..., 1]
        return torch.stack([uy.clamp(min=0), (-uy).clamp(min=0), (-ux).clamp(min=0),
                            ux.clamp(min=0), torch.zeros_like(ux)], -1)

    kind = (torch.arange(b) % 3)[:, None, None]
    pursuit = (0.8 * to_action(chase) + 0.3 * (noise - 0.5)).clamp(0, 1)
    heading = (0.9 * to_action(headings) + 0.2 * (noise - 0.5)).clamp(0, 1)
    return torch.where(kind == 0, noise, torch.where(kind == 1, pursuit, heading))


def run_both(case: str):
    """Step the batch and the references side by side; returns what the tests compare."""
    scene = _scene(case)
    reward = RewardConfig()
    env = MRPE(scene, dtype=DT)
    seeds = torch.arange(SEED0, SEED0 + N_SEEDS, dtype=torch.int64)
    gen = torch.Generator().manual_seed(7)
    ang = torch.rand(N_SEEDS, scene.n_def, generator=gen, dtype=DT) * 2 * torch.pi
    headings = torch.stack([ang.cos(), ang.sin()], -1)
    state, obs = env.reset(seeds)
    refs = [RefEpisode(scene, reward, state.pos[b].numpy()) for b in range(N_SEEDS)]
    for b, ref in enumerate(refs):
        np.testing.assert_allclose(obs[b].numpy(), ref.observation(), rtol=0, atol=1e-12)
    actions_log = []
    counts = dict(intercepts=0, def_damaged=0, int_int=0, arrived=0, wall=0, success=0)
    while state.step < scene.n_steps and not bool(state.ended.all()):
        actions = make_actions(env, state, gen, headings)
        actions_log.append(actions)
        prev = state
        state, obs, ev = env.step(state, actions)
        k = state.step
        for b, ref in enumerate(refs):
            where = f"{case} seed {int(seeds[b])} step {k}"
            if ref.ended:  # a finished episode stays frozen
                assert not bool(ev.active[b]), where
                assert torch.equal(state.pos[b], prev.pos[b]), where
                assert not bool(ev.int_damaged[b].any() | ev.arrived[b].any()
                                | ev.def_damaged[b].any() | ev.ended[b]), where
                continue
            assert bool(ev.active[b]), where
            r_obs, r_ev = ref.step(actions[b].numpy())
            np.testing.assert_allclose(state.pos[b].numpy(), ref.pos, rtol=0, atol=1e-9,
                                       err_msg=where)
            np.testing.assert_allclose(state.vel[b].numpy(), ref.vel, rtol=0, atol=1e-9,
                                       err_msg=where)
            np.testing.assert_allclose(obs[b].numpy(), r_obs, rtol=0, atol=1e-9, err_msg=where)
            assert state.running[b].tolist() == ref.running, where
            assert state.arrived[b].tolist() == ref.arrived, where
            assert ev.def_alive[b].tolist() == r_ev.def_alive, where
            assert ev.nearest[b].tolist() == r_ev.nearest, where
            assert ev.intercepted_by[b].tolist() == r_ev.intercepted_by, where
            assert ev.int_damaged[b].tolist() == r_ev.int_damaged, where
            assert ev.arrived[b].tolist() == r_ev.arrived, where
            assert ev.def_damaged[b].tolist() == r_ev.def_damaged, where
            assert bool(ev.ended[b]) == r_ev.ended, where
            assert state.n_intercepts[b].tolist() == ref.n_icpt, where
            counts["intercepts"] += sum(q >= 0 for q in r_ev.intercepted_by)
            counts["def_damaged"] += sum(r_ev.def_damaged)
            counts["int_int"] += sum(d and c < 0 for d, c in zip(r_ev.int_damaged,
                                                                r_ev.intercepted_by))
            counts["arrived"] += sum(r_ev.arrived)
            counts["wall"] += int(((ref.pos == 0) | (ref.pos == scene.arena)).any())
    assert all(ref.ended for ref in refs)
    assert bool(state.ended.all())
    counts["success"] = sum(ref.finish().success for ref in refs)
    return env, seeds, refs, torch.stack(actions_log), counts


@pytest.fixture(scope="module", params=list(CASES))
def both(request):
    return (request.param, *run_both(request.param))


def test_steps_agree_with_reference(both):
    """Positions, velocities, observations and events agree at every step (run_both)."""
    case, env, seeds, refs, actions, counts = both
    # the comparison is not vacuous: the rules under test actually fired
    assert counts["intercepts"] > 0, counts
    assert counts["arrived"] > 0, counts
    assert counts["wall"] > 0, counts
    assert counts["def_damaged"] > 0, counts
    if case == "4v1":
        assert counts["success"] > 0, counts


def _play(env, policy, seeds, reward):
    return play(env, policy, seeds, reward, keep_terms=True)


def _replay_policy(actions: torch.Tensor):
    def policy(state, obs):
        return actions[state.step]
    return policy


@pytest.mark.parametrize("variant", list(VARIANT_TERMS))
def test_rewards_and_fitness_agree_with_reference(both, variant):
    case, env, seeds, refs, actions, counts = both
    reward = RewardConfig(variant=variant)
    res = _play(env, _replay_policy(actions), seeds, reward)
    outs = [ref.finish() for ref in refs]
    K = res.terms.usual.shape[1]
    assert K == max(o.end_step for o in outs)
    for b, o in enumerate(outs):
        where = f"{case} seed {int(seeds[b])}"
        assert bool(res.success[b]) == o.success, where
        assert int(res.damaged_intruders[b]) == o.damaged, where
        assert int(res.arrived_intruders[b]) == o.arrived, where
        assert int(res.surviving_defenders[b]) == o.surviving, where
        assert float(res.completion_time[b]) == pytest.approx(o.t_c, abs=1e-9), where
        assert float(res.team_fitness[b]) == pytest.approx(o.F_T, abs=1e-6), where
        np.testing.assert_allclose(res.member_fitness[b].numpy(), o.F_m, rtol=0, atol=1e-6,
                                   err_msg=where)
        for name in ("usual", "change", "revised", "sharp", "mask"):
            ref_term = np.zeros((K, env.n_def), dtype=o.terms[name].dtype)
            ref_term[:o.end_step] = o.terms[name]
            got = getattr(res.terms, name)[b].numpy()
            if name == "mask":
                assert (got == ref_term).all(), where
            else:
                np.testing.assert_allclose(got, ref_term, rtol=0, atol=1e-9,
                                           err_msg=f"{where} term {name}")
        # the revised ramp hands out exactly the sharp values (Eq. 15)
        np.testing.assert_allclose(res.terms.revised[b].sum(0).numpy(),
                                   res.terms.sharp[b].sum(0).numpy(), rtol=0, atol=1e-9)
        assert float(res.team_reward_full[b]) == pytest.approx(o.R_T["full"], abs=1e-7), where
        assert float(res.team_reward[b]) == pytest.approx(o.R_T[variant], abs=1e-7), where
        own = variant_reward(res.terms, variant)[b].numpy()
        ref_own = np.zeros((K, env.n_def))
        ref_own[:o.end_step] = sum(o.terms[t] for t in VARIANT_TERMS[variant])
        np.testing.assert_allclose(own, ref_own, rtol=0, atol=1e-9, err_msg=where)


def _step_all(env, seeds, actions):
    """Every state, observation and event of a batch stepped to its end."""
    state, obs = env.reset(seeds)
    out = [(state, obs, None)]
    while state.step < env.cfg.n_steps and not bool(state.ended.all()):
        state, obs, ev = env.step(state, actions[state.step])
        out.append((state, obs, ev))
    return out


_STATE_FIELDS = ("pos", "vel", "running", "arrived", "ended", "end_step", "n_intercepts",
                 "last_intercept", "prev_features")
_EVENT_FIELDS = ("active", "def_alive", "nearest", "intercepted_by", "int_damaged", "arrived",
                 "def_damaged", "ended")


@pytest.mark.parametrize("case", list(CASES))
def test_batch_steps_equal_single_episode_steps_and_repeat(case):
    """env.step on B episodes == on each alone (B = 1), exactly, at every step, as long as
    that episode runs; and stepping the same seeds again gives the same bits."""
    scene = _scene(case)
    env = MRPE(scene, dtype=DT)
    b = 6
    seeds = torch.arange(SEED0 + 100, SEED0 + 100 + b, dtype=torch.int64)
    gen = torch.Generator().manual_seed(13)
    actions = torch.rand(scene.n_steps, b, scene.n_def, 5, generator=gen, dtype=DT)
    whole = _step_all(env, seeds, actions)
    again = _step_all(env, seeds, actions)
    assert len(whole) == len(again)
    for (s1, o1, e1), (s2, o2, e2) in zip(whole, again):
        assert torch.equal(o1, o2)
        for f in _STATE_FIELDS:
            assert torch.equal(getattr(s1, f), getattr(s2, f)), f
    for e in range(b):
        alone = _step_all(env, seeds[e:e + 1], actions[:, e:e + 1])
        for k, (s1, o1, e1) in enumerate(alone):
            s2, o2, e2 = whole[k]
            assert torch.equal(o1[0], o2[e]), (e, k)
            for f in _STATE_FIELDS:
                assert torch.equal(getattr(s1, f)[0], getattr(s2, f)[e]), (f, e, k)
            if e1 is not None:
                for f in _EVENT_FIELDS:
                    assert torch.equal(getattr(e1, f)[0], getattr(e2, f)[e]), (f, e, k)
        # after its end, the episode stays frozen inside the batch
        last = alone[-1][0]
        for s2, _, _ in whole[len(alone):]:
            assert torch.equal(s2.pos[e], last.pos[0]) and torch.equal(s2.running[e], last.running[0])


@pytest.mark.parametrize("case", list(CASES))
def test_batch_equals_single_episodes_and_is_repeatable(case):
    """B episodes together == each alone (B = 1) with the same seed, exactly; and the same
    seeds give the same result twice."""
    scene = _scene(case)
    env = MRPE(scene, dtype=DT)
    reward = RewardConfig()
    b = 6
    seeds = torch.arange(SEED0, SEED0 + b, dtype=torch.int64)
    gen = torch.Generator().manual_seed(11)
    actions = torch.rand(scene.n_steps + 1, b, scene.n_def, 5, generator=gen, dtype=DT)
    whole = _play(env, _replay_policy(actions), seeds, reward)
    again = _play(env, _replay_policy(actions), seeds, reward)
    for name in ("success", "completion_time", "team_fitness", "member_fitness",
                 "team_reward_full", "team_reward"):
        assert torch.equal(getattr(whole, name), getattr(again, name)), name
    for x, y in zip(whole.terms, again.terms):
        assert torch.equal(x, y)
    assert torch.equal(whole.final_state.pos, again.final_state.pos)
    for e in range(b):
        one = _play(env, _replay_policy(actions[:, e:e + 1]), seeds[e:e + 1], reward)
        k = one.terms.usual.shape[1]
        for name in ("success", "completion_time", "team_fitness", "member_fitness",
                     "damaged_intruders", "arrived_intruders", "surviving_defenders"):
            assert torch.equal(getattr(one, name)[0], getattr(whole, name)[e]), (name, e)
        # R_T is a sum over the batch's padded step axis, so its rounding may depend on
        # the padding length (the summed terms themselves are compared exactly below).
        for name in ("team_reward_full", "team_reward"):
            x, y = float(getattr(one, name)[0]), float(getattr(whole, name)[e])
            assert x == pytest.approx(y, rel=1e-13, abs=1e-12), (name, e)
        for name in ("usual", "change", "revised", "sharp", "mask"):
            x = getattr(one.terms, name)[0]
            y = getattr(whole.terms, name)[e]
            assert torch.equal(x, y[:k]), (name, e)
            assert not y[k:].any(), (name, e)
        for name in ("pos", "vel", "running", "arrived", "n_intercepts", "last_intercept"):
            assert torch.equal(getattr(one.final_state, name)[0],
                               getattr(whole.final_state, name)[e]), (name, e)
    # resetting alone gives the same spawn as inside the batch
    s_all, o_all = env.reset(seeds)
    s_one, o_one = env.reset(seeds[2:3])
    assert torch.equal(s_all.pos[2], s_one.pos[0]) and torch.equal(o_all[2], o_one[0])


@pytest.mark.parametrize("case", list(CASES))
def test_spawn_follows_spec(case):
    """Spawn rings, no two agents within d_col, all at rest and running, o^0 = [p^0, p^0]."""
    scene = _scene(case)
    env = MRPE(scene, dtype=DT)
    seeds = torch.arange(0, 256, dtype=torch.int64)
    state, obs = env.reset(seeds)
    c = torch.tensor(scene.center, dtype=DT)
    r = torch.linalg.vector_norm(state.pos - c, dim=-1)
    R = scene.arena / 2
    nd = scene.n_def
    assert (r[:, :nd] >= scene.def_spawn[0] * R).all() and (r[:, :nd] <= scene.def_spawn[1] * R).all()
    assert (r[:, nd:] >= scene.int_spawn[0] * R).all() and (r[:, nd:] <= scene.int_spawn[1] * R).all()
    d = torch.linalg.vector_norm(state.pos[:, :, None] - state.pos[:, None], dim=-1)
    d = d + torch.eye(scene.n_agents, dtype=DT) * 1e9
    assert (d > scene.d_col).all()
    assert (state.pos >= 0).all() and (state.pos <= scene.arena).all()
    assert not state.vel.any() and state.running.all() and state.step == 0
    half = obs.shape[-1] // 2
    assert torch.equal(obs[..., :half], obs[..., half:])
    for b in range(0, 256, 37):
        ref = RefEpisode(scene, RewardConfig(), state.pos[b].numpy())
        np.testing.assert_allclose(obs[b].numpy(), ref.observation(), rtol=0, atol=1e-12)
    # defender angles cover the circle (not a degenerate draw)
    ang = torch.atan2(state.pos[:, 0, 1] - c[1], state.pos[:, 0, 0] - c[0])
    assert ang.min() < -2.5 and ang.max() > 2.5
