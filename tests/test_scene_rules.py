"""One test per SPEC §1-3 rule, on hand-built states whose answers are worked out by hand.

Defaults of SceneConfig: arena 200, centre (100, 100), d_c = 12, dt = 0.1, defenders
a_max 4 / v_max 12, intruders a_max 2 / v_max 6, d_col 2, d = 15, k_rho 1, k_v 3, g = 2.
"""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from mrpm_cli.config import RewardConfig, SceneConfig
from mrpm_cli.fitness import member_fitness, team_fitness
from mrpm_cli.rewards import (episode_terms, revised_ramp, step_sharp_values, team_reward,
                              usual_reward, variant_reward)
from mrpm_cli.scene import MRPE
from mrpm_cli.scene.rollout import play, summarise

F64 = torch.float64


def scene(nd: int, ni: int, **kw) -> SceneConfig:
    return SceneConfig(n_def=nd, n_int=ni, **kw)


def hand_state(env: MRPE, pos, vel=None, running=None, **kw):
    """A one-episode state (B = 1) with the given positions (N, 2), velocities, Run flags."""
    state, _ = env.reset(torch.tensor([0], dtype=torch.int64))
    pos = torch.tensor(pos, dtype=F64)[None]
    vel = torch.zeros_like(pos) if vel is None else torch.tensor(vel, dtype=F64)[None]
    run = state.running if running is None else torch.tensor(running)[None]
    return dataclasses.replace(state, pos=pos, vel=vel, running=run, **kw)


def zeros_action(env: MRPE) -> torch.Tensor:
    return torch.zeros(1, env.n_def, 5, dtype=F64)


def action(*rows) -> torch.Tensor:
    return torch.tensor([list(r) for r in rows], dtype=F64)[None]


def dist(state, i: int, j: int) -> float:
    return float(torch.linalg.vector_norm(state.pos[0, i] - state.pos[0, j]))


# ---------------------------------------------------------------- collisions

@pytest.mark.parametrize("offset, hits", [(1.95, True), (2.10, False)])
def test_fast_defender_passing_through_intruder_within_a_step_intercepts(offset, hits):
    """Defender at 12 units/s moves 1.2 in one step; it passes the intruder at a closest
    distance of ~1.95 <= d_col while both the start and end distances are ~2.04 > d_col."""
    env = MRPE(scene(1, 1), dtype=F64)
    s0 = hand_state(env, [[59.4, 60.0 - offset], [60.0, 60.0]], [[12.0, 0.0], [0.0, 0.0]])
    assert dist(s0, 0, 1) > 2.0
    s1, _, ev = env.step(s0, zeros_action(env))
    # the defender keeps its speed: 12 units/s * 0.1 s
    assert s1.pos[0, 0].tolist() == pytest.approx([60.6, 60.0 - offset], abs=1e-12)
    assert dist(s1, 0, 1) > 2.0  # an end-of-step check alone would see no collision
    assert bool(ev.int_damaged[0, 0]) is hits
    assert ev.intercepted_by[0].tolist() == ([0] if hits else [-1])
    assert s1.running[0].tolist() == [True, not hits]
    assert s1.n_intercepts[0].tolist() == [1 if hits else 0]
    assert s1.last_intercept[0].tolist() == [1 if hits else 0]
    assert not bool(ev.def_damaged.any())  # a defender-intruder hit spares the defender


def test_defender_defender_collision_damages_both():
    """Closing at 10 units/s from 2.8 apart: 1.8 at the step's end."""
    env = MRPE(scene(2, 1), dtype=F64)
    s0 = hand_state(env, [[50.0, 50.0], [52.8, 50.0], [150.0, 150.0]],
                    [[5.0, 0.0], [-5.0, 0.0], [0.0, 0.0]])
    s1, _, ev = env.step(s0, zeros_action(env))
    assert ev.def_damaged[0].tolist() == [True, True]
    assert s1.running[0].tolist() == [False, False, True]
    assert ev.intercepted_by[0].tolist() == [-1] and not bool(ev.int_damaged.any())
    assert s1.n_intercepts[0].tolist() == [0, 0]
    assert not bool(ev.ended[0])  # the intruder still runs
    # done defenders no longer move, whatever their action
    s2, _, _ = env.step(s1, action([1, 0, 0, 1, 0], [1, 0, 0, 1, 0]))
    assert torch.equal(s2.pos[0, :2], s1.pos[0, :2])


def test_intruder_intruder_collision_damages_both_without_credit():
    env = MRPE(scene(1, 2), dtype=F64)
    s0 = hand_state(env, [[170.0, 170.0], [30.0, 30.0], [31.5, 30.0]])
    s1, _, ev = env.step(s0, zeros_action(env))
    assert ev.int_damaged[0].tolist() == [True, True]
    assert ev.intercepted_by[0].tolist() == [-1, -1]
    assert ev.arrived[0].tolist() == [False, False]
    assert s1.running[0].tolist() == [True, False, False]
    assert s1.n_intercepts[0].tolist() == [0] and not bool(ev.def_damaged.any())
    # every intruder is done: the episode ends in this step
    assert bool(ev.ended[0]) and bool(s1.ended[0]) and int(s1.end_step[0]) == 1


@pytest.mark.parametrize("near", [0, 1])
def test_two_defenders_hit_one_intruder_credit_goes_to_the_nearest(near):
    """Intruder at (100, 60); defenders 1.0 and 1.8 from it on opposite sides (2.8 apart,
    so they do not collide with each other). Only the intruder is damaged; the nearer
    defender is credited, whatever its index."""
    env = MRPE(scene(2, 1), dtype=F64)
    ys = [59.0, 61.8] if near == 0 else [61.8, 59.0]
    s0 = hand_state(env, [[100.0, ys[0]], [100.0, ys[1]], [100.0, 60.0]])
    s1, _, ev = env.step(s0, zeros_action(env))
    assert ev.int_damaged[0].tolist() == [True]
    assert ev.def_damaged[0].tolist() == [False, False]
    assert ev.intercepted_by[0].tolist() == [near]
    expected = [0, 0]
    expected[near] = 1
    assert s1.n_intercepts[0].tolist() == expected
    assert s1.last_intercept[0].tolist() == expected  # step 1
    assert s1.running[0].tolist() == [True, True, False]


@pytest.mark.parametrize("with_defender", [True, False])
def test_damage_is_resolved_before_arrival(with_defender):
    """Intruder 12.3 from the centre heading in at 6 units/s: it ends the step ~11.70 from
    the centre (inside d_c = 12). A defender at rest 1.5 beside its path hits it during the
    same step: damaged, not arrived. Without the defender it arrives."""
    env = MRPE(scene(1, 1), dtype=F64)
    d_pos = [101.5, 111.7] if with_defender else [40.0, 40.0]
    s0 = hand_state(env, [d_pos, [100.0, 112.3]], [[0.0, 0.0], [0.0, -6.0]])
    s1, _, ev = env.step(s0, zeros_action(env))
    r = float(torch.linalg.vector_norm(s1.pos[0, 1] - env.center))
    assert 11.6 < r < 12.0
    assert ev.int_damaged[0].tolist() == [with_defender]
    assert ev.arrived[0].tolist() == [not with_defender]
    assert s1.arrived[0].tolist() == [not with_defender]
    assert ev.intercepted_by[0].tolist() == ([0] if with_defender else [-1])
    assert not bool(s1.running[0, 1]) and bool(ev.ended[0])


def test_done_agents_neither_move_nor_collide_nor_are_observed():
    """2v2. Defender 0 at 12 units/s runs straight through a done intruder (agent 2) at
    (51, 50). Defender 1 is done, near the running intruder 3 (5 apart): the intruder
    ignores it (no neighbour: pure attraction). Hand-set velocities of done agents do not
    move them."""
    env = MRPE(scene(2, 2), dtype=F64)
    s0 = hand_state(env, [[50.0, 50.0], [155.0, 160.0], [51.0, 50.0], [160.0, 160.0]],
                    [[12.0, 0.0], [5.0, 0.0], [3.0, 4.0], [0.0, 0.0]],
                    running=[True, False, False, True])
    s1, obs, ev = env.step(s0, action([0, 0, 0, 0, 0], [0, 0, 0, 1, 0]))
    assert s1.pos[0, 0].tolist() == pytest.approx([51.2, 50.0], abs=1e-12)
    assert torch.equal(s1.pos[0, 1], s0.pos[0, 1]) and torch.equal(s1.pos[0, 2], s0.pos[0, 2])
    assert not bool(ev.int_damaged.any()) and not bool(ev.def_damaged.any())
    assert ev.def_alive[0].tolist() == [True, False]
    assert s1.running[0].tolist() == [True, False, False, True]
    # intruder 3: a = 2 * unit((100,100) - (160,160)) = -sqrt(2) (1, 1); v = a * dt
    a = -math.sqrt(2.0)
    assert s1.vel[0, 3].tolist() == pytest.approx([0.1 * a, 0.1 * a], abs=1e-12)
    # observations: done agents contribute zeros and Run = 0
    p0 = obs[0, 0, 20:]  # p_0^t: chi_0, chi_01 (done), chi_02 (done), chi_03
    assert p0[4] == 1.0
    assert p0[5:15].tolist() == [0.0] * 10
    assert p0[19] == 1.0
    p1 = obs[0, 1, 20:]  # the done defender's own Run is 0; it still sees defender 0
    assert p1[4] == 0.0
    assert [p1[5], p1[6], p1[9]] == pytest.approx(
        [(50 + 1.2 - 155) / 200, (50 - 160) / 200, 1.0], abs=1e-12)


def test_walls_clip_position_and_zero_the_pushing_velocity():
    env = MRPE(scene(2, 1), dtype=F64)
    s0 = hand_state(env, [[199.5, 100.0], [0.5, 0.3], [100.0, 180.0]],
                    [[11.0, 3.0], [-6.0, -6.0], [0.0, 0.0]])
    s1, _, _ = env.step(s0, zeros_action(env))
    # defender 0: (199.5 + 1.1, 100 + 0.3) -> x clipped to 200, v_x zeroed, v_y kept
    assert s1.pos[0, 0].tolist() == pytest.approx([200.0, 100.3], abs=1e-12)
    assert s1.vel[0, 0].tolist() == pytest.approx([0.0, 3.0], abs=1e-12)
    # defender 1: (0.5 - 0.6, 0.3 - 0.6) -> both clipped to 0, both components zeroed
    assert s1.pos[0, 1].tolist() == [0.0, 0.0]
    assert s1.vel[0, 1].tolist() == [0.0, 0.0]
    # pushing on into the wall: defender 0 accelerates right (v_x 0.4 -> clipped away)
    s2, _, _ = env.step(s1, action([0, 0, 0, 1, 0], [0, 0, 0, 0, 0]))
    assert s2.pos[0, 0].tolist() == pytest.approx([200.0, 100.6], abs=1e-12)
    assert s2.vel[0, 0].tolist() == pytest.approx([0.0, 3.0], abs=1e-12)


def test_episode_ends_at_the_horizon():
    env = MRPE(scene(1, 1), dtype=F64)
    s0 = hand_state(env, [[60.0, 60.0], [190.0, 20.0]], step=env.cfg.n_steps - 1)
    s1, _, ev = env.step(s0, zeros_action(env))
    assert bool(ev.ended[0]) and int(s1.end_step[0]) == 300
    assert bool(s1.running[0, 1])  # still running: not damaged, not arrived


# ---------------------------------------------------------------- observation

def test_observation_layout_index_by_index_2v1():
    """2v1 with hand-computed motion: defenders coast, the intruder (no neighbour, at rest,
    straight above the centre) accelerates (0, -2): v = (0, -0.2), moves (0, -0.02)."""
    env = MRPE(scene(2, 1), dtype=F64)
    assert env.cfg.obs_dim == 30
    sentinel = torch.arange(30, dtype=F64).reshape(1, 2, 15) + 1000
    s0 = hand_state(env, [[20.0, 40.0], [100.0, 50.0], [100.0, 180.0]],
                    [[6.0, -3.0], [0.0, 12.0], [0.0, 0.0]], prev_features=sentinel)
    s1, obs, _ = env.step(s0, zeros_action(env))
    assert obs.shape == (1, 2, 30)
    assert torch.equal(obs[0, :, :15], sentinel[0])  # p^{t-1}: the previous features
    x0, y0, x1, y1, xi, yi = 20.6, 39.7, 100.0, 51.2, 100.0, 179.98
    p0 = [x0 / 200, y0 / 200, 6 / 12, -3 / 12, 1,
          (x1 - x0) / 200, (y1 - y0) / 200, (0 - 6) / 12, (12 + 3) / 12, 1,
          (xi - x0) / 200, (yi - y0) / 200, (0 - 6) / 12, (-0.2 + 3) / 12, 1]
    p1 = [x1 / 200, y1 / 200, 0 / 12, 12 / 12, 1,
          (x0 - x1) / 200, (y0 - y1) / 200, (6 - 0) / 12, (-3 - 12) / 12, 1,
          (xi - x1) / 200, (yi - y1) / 200, (0 - 0) / 12, (-0.2 - 12) / 12, 1]
    assert obs[0, 0, 15:].tolist() == pytest.approx(p0, abs=1e-12)
    assert obs[0, 1, 15:].tolist() == pytest.approx(p1, abs=1e-12)
    # the next observation starts with this one's p^t
    _, obs2, _ = env.step(s1, zeros_action(env))
    assert torch.equal(obs2[0, :, :15], obs[0, :, 15:])


# ---------------------------------------------------------------- intruder rule (Eq. 2)

def test_intruder_without_neighbours_is_attracted_with_a_max():
    """F = unit(1 * ((100,100) - (40,100)) + 3 * (0 - (0, 2))) = unit(60, -6)."""
    env = MRPE(scene(1, 1), dtype=F64)
    s0 = hand_state(env, [[150.0, 150.0], [40.0, 100.0]], [[0.0, 0.0], [0.0, 2.0]])
    s1, _, _ = env.step(s0, zeros_action(env))
    n = math.sqrt(60 ** 2 + 6 ** 2)
    a = [2 * 60 / n, -2 * 6 / n]
    v = [0.1 * a[0], 2.0 + 0.1 * a[1]]
    assert s1.vel[0, 1].tolist() == pytest.approx(v, abs=1e-12)
    assert s1.pos[0, 1].tolist() == pytest.approx([40 + 0.1 * v[0], 100 + 0.1 * v[1]],
                                                  abs=1e-12)
    dv = (s1.vel[0, 1] - s0.vel[0, 1]) / 0.1
    assert float(torch.linalg.vector_norm(dv)) == pytest.approx(2.0, abs=1e-12)


@pytest.mark.parametrize("v_def, gain, expected_ax", [
    (-12.0, 2.0, 2 * (-0.5) * (4 / 9 + 1)),  # approaching: cos = -1 -> phi = -13/18
    (12.0, 2.0, 2 * (-0.5) * (4 / 9)),  # receding: min(cos, 0) = 0 -> phi = -2/9
    (-12.0, 10.0, -2.0),  # g = 10: -65/9, clipped to a_max = 2
])
def test_intruder_with_one_neighbour_is_repelled(v_def, gain, expected_ax):
    """Defender 5 to the right of an intruder at rest: n_ij = (1, 0), (1 - 5/15)^2 = 4/9;
    a = g * phi * n_ij points away from the defender (-x)."""
    env = MRPE(scene(1, 1, evasion_gain=gain), dtype=F64)
    s0 = hand_state(env, [[45.0, 100.0], [40.0, 100.0]], [[v_def, 0.0], [0.0, 0.0]])
    s1, _, ev = env.step(s0, zeros_action(env))
    assert not bool(ev.int_damaged.any())
    assert s1.vel[0, 1].tolist() == pytest.approx([0.1 * expected_ax, 0.0], abs=1e-12)


# ---------------------------------------------------------------- rewards

def test_usual_reward_by_hand():
    """2v2: D0 (100, 60), D1 (110, 60) are 10 apart (crowding (1 - 10/15)^2 = 1/9);
    I0 (100, 40) runs, I1 is done (arrived: D = 0; damaged: D = 1)."""
    sc, rw = scene(2, 2), RewardConfig()
    c = torch.tensor(sc.center, dtype=F64)
    pos = torch.tensor([[[100.0, 60.0], [110.0, 60.0], [100.0, 40.0], [10.0, 10.0]]], dtype=F64)
    run = torch.tensor([[True, True, True, False]])
    crowd = 1 / 9
    d1 = math.hypot(10, 20) / 200
    for arrived, d_i1 in (([False, True], 0.0), ([False, False], 1.0)):
        r = usual_reward(pos, run, torch.tensor([arrived]), sc, rw, c)[0]
        region = (0.3 + d_i1) / 2
        assert r.tolist() == pytest.approx([2 * (0.3 - 0.1) + region - crowd,
                                            2 * (0.3 - d1) + region - crowd], abs=1e-12)
    # D1 done: no crowding for D0; no running intruder: no pursuit terms
    run2 = torch.tensor([[True, False, False, False]])
    r = usual_reward(pos, run2, torch.tensor([[False, True]]), sc, rw, c)[0]
    assert float(r[0]) == pytest.approx((1.0 + 0.0) / 2, abs=1e-12)


def test_usual_reward_across_an_interception_by_hand():
    """1v2: D0 (150, 100) is 1 unit from I0 (151, 100); I1 (100, 160) is 60 from the centre
    and 78.1 from D0. Before I0 is intercepted, i~ = I0:
    k(0.255 - 0.005) + (0.255 + 0.3)/2; after, i~ = I1 and D_I0 = 1:
    k(0.3 - 0.3905) + (1 + 0.3)/2. The switch of i~ costs more than D_I0 gains once
    k > 0.3725 / 0.3405 = 1.094, so k_alpha = 2 makes an interception lower r_usu."""
    sc = scene(1, 2)
    c = torch.tensor(sc.center, dtype=F64)
    pos = torch.tensor([[[150.0, 100.0], [151.0, 100.0], [100.0, 160.0]]], dtype=F64)
    d_i1 = math.hypot(50, 60) / 200
    for k in (2.0, 0.5):
        rw = RewardConfig(k_alpha=k)
        before = usual_reward(pos, torch.tensor([[True, True, True]]),
                              torch.tensor([[False, False]]), sc, rw, c)[0, 0]
        after = usual_reward(pos, torch.tensor([[True, False, True]]),
                             torch.tensor([[False, False]]), sc, rw, c)[0, 0]
        assert float(before) == pytest.approx(k * (0.255 - 0.005) + (0.255 + 0.3) / 2, abs=1e-12)
        assert float(after) == pytest.approx(k * (0.3 - d_i1) + (1 + 0.3) / 2, abs=1e-12)
        assert (after < before) if k == 2.0 else (after > before)


def test_sharp_values_by_hand():
    """2v3, step 50 (T_e = 5): intruder 0 arrives, intruder 1 is intercepted by D0,
    D1 is damaged. D0's nearest is I0, D1's is I1."""
    sc, rw = scene(2, 3), RewardConfig()
    sv = step_sharp_values(torch.tensor([[0, 1]]), torch.tensor([[-1, 0, -1]]),
                           torch.tensor([[True, False, False]]),
                           torch.tensor([[False, True]]), 50, sc, rw)[0]
    assert sv.tolist() == pytest.approx([-5.0, -5.0 / 3 + 10.0 - 10.0], abs=1e-5)


def test_sharp_values_keep_float64():
    """A rollout keeps the scene's dtype in every reward term (float64 is the tests'
    reference precision)."""
    sc, rw = scene(2, 3), RewardConfig()
    env = MRPE(sc, dtype=F64)
    res = play(env, lambda state, obs: torch.zeros(1, 2, 5, dtype=F64),
               torch.tensor([3]), rw, keep_terms=True)
    assert res.terms.sharp.dtype == F64


def test_revised_ramp_sums_to_the_sharp_value_with_the_right_shape():
    """Event S = 3 at step 4 (T_e = 0.4): 3 * 2 * 0.01 * k / (0.4 * 0.5) = 0.3 k, k = 1..4.
    Event S = -1 at step 2: -k / 3, k = 1..2. They superpose."""
    sharp = torch.zeros(1, 6, 1, dtype=F64)
    sharp[0, 3, 0] = 3.0
    r = revised_ramp(sharp)[0, :, 0]
    assert r.tolist() == pytest.approx([0.3, 0.6, 0.9, 1.2, 0.0, 0.0], abs=1e-12)
    dt, t_e = 0.1, 0.4
    assert r.tolist()[:4] == pytest.approx(
        [3.0 * 2 * dt * dt * k / (t_e * (t_e + dt)) for k in range(1, 5)], abs=1e-12)
    assert float(r.sum()) == pytest.approx(3.0, abs=1e-13)
    sharp[0, 1, 0] = -1.0
    r = revised_ramp(sharp)[0, :, 0]
    assert r.tolist() == pytest.approx([0.3 - 1 / 3, 0.6 - 2 / 3, 0.9, 1.2, 0, 0], abs=1e-12)
    # any event values: the ramp hands out exactly their total, increasing up to each event
    g = torch.Generator().manual_seed(0)
    s = torch.randn(3, 300, 2, generator=g, dtype=F64) * (torch.rand(3, 300, 2, generator=g,
                                                                       dtype=F64) < 0.02)
    assert torch.allclose(revised_ramp(s).sum(1), s.sum(1), atol=1e-12, rtol=0)
    one = torch.zeros(1, 300, 1, dtype=F64)
    one[0, 299, 0] = 10.0
    ramp = revised_ramp(one)[0, :, 0]
    assert (ramp.diff() > 0).all() and float(ramp[-1]) == pytest.approx(2 * 10 / 301)


def test_reward_variants_on_a_hand_made_example():
    """B = 1, K = 3, two defenders; defender 1 is done at the start of step 3 (masked)."""
    usual = torch.tensor([[[1.0, 2.0], [3.0, 5.0], [4.0, 7.0]]], dtype=F64)
    sharp = torch.tensor([[[0.0, 0.0], [0.0, 0.6], [6.0, 9.0]]], dtype=F64)
    mask = torch.tensor([[[True, True], [True, True], [True, False]]])
    t = episode_terms(usual, sharp, mask)

    def close(x: torch.Tensor, rows) -> bool:
        return torch.allclose(x[0], torch.tensor(rows, dtype=F64), rtol=0, atol=1e-12)

    assert close(t.usual, [[1, 2], [3, 5], [4, 0]])
    assert close(t.change, [[0, 0], [2, 3], [1, 0]])  # 0 at the first step
    assert close(t.sharp, [[0, 0], [0, 0.6], [6, 0]])
    # d0: 6 at step 3 -> 2k*6/12 = k; d1: 0.6 at step 2 -> 2k*0.6/6 = 0.2k
    assert close(t.revised, [[1, 0.2], [2, 0.4], [3, 0]])
    expected = {
        "full": [[2, 2.2], [7, 8.4], [8, 0]],
        "u": [[1, 2], [3, 5.6], [10, 0]],
        "ur": [[2, 2.2], [5, 5.4], [7, 0]],
        "uc": [[1, 2], [5, 8], [5, 0]],
    }
    for v, rows in expected.items():
        assert close(variant_reward(t, v), rows), v
        assert float(team_reward(t, v)[0]) == pytest.approx(sum(map(sum, rows))), v
    assert float(team_reward(t)[0]) == pytest.approx(27.6)


# ---------------------------------------------------------------- fitness and success

def test_team_and_member_fitness_worked_examples():
    T = 30.0
    # success: 3 damaged, 2 alive, T_c = 12.3 -> 30000 + 2000 + 17.7
    # failure: 1 damaged, 1 alive, T_c = 30 -> 10000 + 1000 + 30
    ft = team_fitness(torch.tensor([True, False]), torch.tensor([3.0, 1.0], dtype=F64),
                      torch.tensor([2.0, 1.0], dtype=F64), torch.tensor([12.3, 30.0], dtype=F64), T)
    assert ft.tolist() == pytest.approx([32017.7, 11030.0], abs=1e-9)
    # 2 interceptions, alive, last at 8.5 s -> 20000 + 1000 + 21.5; none, dead -> 0
    fm = member_fitness(torch.tensor([[2.0, 0.0]], dtype=F64), torch.tensor([[1.0, 0.0]], dtype=F64),
                        torch.tensor([[8.5, 0.0]], dtype=F64), T)
    assert fm[0].tolist() == pytest.approx([21021.5, 0.0], abs=1e-9)


def _final(env: MRPE, running, arrived, end_step, n_icpt, last):
    state, _ = env.reset(torch.tensor([0], dtype=torch.int64))
    return dataclasses.replace(
        state, running=torch.tensor([running]), arrived=torch.tensor([arrived]),
        ended=torch.tensor([True]), end_step=torch.tensor([end_step]),
        n_intercepts=torch.tensor([n_icpt]), last_intercept=torch.tensor([last]),
        step=end_step)


@pytest.mark.parametrize("name, running, arrived, end_step, n_icpt, last, succ, F_T, F_m, end_sv", [
    # every intruder damaged, every defender alive
    ("success", [True, True, False, False, False], [False] * 3, 123, [2, 1], [85, 123], True,
     30000 + 2000 + 17.7, [21021.5, 11017.7], [61.5, 61.5]),
    # one intruder arrived
    ("arrived", [True, True, False, False, False], [False, True, False], 200, [2, 0], [150, 0],
     False, 20000 + 2000 + 20.0, [20000 + 1000 + 15.0, 1000.0], [-100.0, -100.0]),
    # one intruder still running at T
    ("running", [True, True, False, False, True], [False] * 3, 300, [1, 1], [10, 20], False,
     20000 + 2000 + 30.0, [10000 + 1000 + 29.0, 10000 + 1000 + 28.0], [-150.0, -150.0]),
    # all intruders damaged but defender 1 was damaged at step 100
    ("defender lost", [True, False, False, False, False], [False] * 3, 150, [2, 1], [140, 100],
     False, 30000 + 1000 + 15.0, [20000 + 1000 + 16.0, 10000 + 0 + 20.0], [-75.0, 0.0]),
])
def test_success_fitness_and_end_event(name, running, arrived, end_step, n_icpt, last, succ,
                                       F_T, F_m, end_sv):
    env = MRPE(scene(2, 3), dtype=F64)
    state = _final(env, running, arrived, end_step, n_icpt, last)
    k = end_step
    usual = torch.zeros(1, k, 2, dtype=F64)
    sharp = torch.zeros(1, k, 2, dtype=F64)
    mask = torch.ones(1, k, 2, dtype=torch.bool)
    if not running[1]:
        mask[0, 100:, 1] = False  # done at the start of step 101
    res = summarise(env, state, usual, sharp, mask, RewardConfig(), keep_terms=True)
    assert bool(res.success[0]) is succ, name
    assert float(res.completion_time[0]) == pytest.approx(end_step / 10)
    assert float(res.team_fitness[0]) == pytest.approx(F_T, abs=1e-9), name
    assert res.member_fitness[0].tolist() == pytest.approx(F_m, abs=1e-9), name
    # (d): +5 T_c / -5 T_c at the last step, only for defenders alive at the end
    assert res.terms.sharp[0, k - 1].tolist() == pytest.approx(end_sv, abs=1e-9), name
    assert not res.terms.sharp[0, :k - 1].any()
    assert res.terms.revised[0].sum(0).tolist() == pytest.approx(end_sv, abs=1e-9)
