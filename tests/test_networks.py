"""Stacked actors and critics: batched forward vs plain nn.Linear, flat vectors, slots."""

import pytest
import torch
from torch import nn

from mrpm_cli.config import NetConfig, SceneConfig
from mrpm_cli.policies.networks import (Critics, TeamActors, compose_flat, make_target,
                                        own_action_inputs, population_policy, soft_update,
                                        team_policy)

P, N_DEF, OBS, LAYERS, WIDTH = 4, 3, 20, 5, 16


def _actors(seed: int = 0, n_teams: int = P) -> TeamActors:
    return TeamActors(n_teams, N_DEF, OBS, LAYERS, WIDTH,
                      generator=torch.Generator().manual_seed(seed))


def _linear_stack(mlp, m: int, out_act: nn.Module | None) -> nn.Sequential:
    """The m-th model of a StackedMLP as a plain nn.Sequential of nn.Linear."""
    mods: list[nn.Module] = []
    for l in range(mlp.layers):
        w, b = mlp.weight(l)[m], mlp.bias(l)[m]
        lin = nn.Linear(w.shape[0], w.shape[1])
        with torch.no_grad():
            lin.weight.copy_(w.T)
            lin.bias.copy_(b)
        mods.append(lin)
        if l < mlp.layers - 1:
            mods.append(nn.ReLU())
    if out_act is not None:
        mods.append(out_act)
    return nn.Sequential(*mods)


def test_batched_forward_equals_per_team_per_agent_loop():
    actors = _actors()
    obs = torch.randn(P, 7, N_DEF, OBS)
    with torch.no_grad():
        got = actors(obs)
        assert got.shape == (P, 7, N_DEF, 5)
        for p in range(P):
            for i in range(N_DEF):
                net = _linear_stack(actors.net, p * N_DEF + i, nn.Sigmoid())
                torch.testing.assert_close(got[p, :, i], net(obs[p, :, i]))
    assert ((got > 0) & (got < 1)).all()


def test_single_team_views_match_the_population_forward():
    actors = _actors()
    obs = torch.randn(P, 6, N_DEF, OBS)
    with torch.no_grad():
        full = actors(obs)
    for p in range(P):
        torch.testing.assert_close(team_policy(actors, p)(None, obs[p]), full[p])
    pop_actions = population_policy(actors)(None, obs.reshape(P * 6, N_DEF, OBS))
    torch.testing.assert_close(pop_actions, full.reshape(P * 6, N_DEF, 5))


def test_init_matches_linear_bounds_and_is_seeded():
    a, b, c = _actors(1), _actors(1), _actors(2)
    assert torch.equal(a.flat(), b.flat()) and not torch.equal(a.flat(), c.flat())
    bound = 1 / OBS ** 0.5
    assert a.net.w0.abs().max() <= bound and a.net.w0.abs().max() > 0.9 * bound


def test_flat_round_trip_and_layout():
    actors = _actors()
    d_agent = OBS * WIDTH + WIDTH + 3 * (WIDTH * WIDTH + WIDTH) + WIDTH * 5 + 5
    assert actors.agent_dim == d_agent and actors.dim == N_DEF * d_agent
    x = actors.flat()
    assert x.shape == (P, actors.dim)
    new = torch.randn_like(x)
    actors.load_flat(new)
    torch.testing.assert_close(actors.flat(), new, rtol=0, atol=0)
    # agent-major: slot i of team p is a contiguous block, starting with w0 row-major
    blk = new[2, 1 * d_agent:2 * d_agent]
    torch.testing.assert_close(actors.net.w0[2 * N_DEF + 1].reshape(-1), blk[:OBS * WIDTH])
    torch.testing.assert_close(actors.get_slot(2, 1), blk)
    with pytest.raises(ValueError):
        actors.load_flat(new[:, :-1])


def test_team_and_slot_ops_and_compose():
    actors = _actors()
    before = actors.flat().clone()
    team = torch.randn(actors.dim)
    actors.set_team(1, team)
    after = actors.flat()
    torch.testing.assert_close(after[1], team)
    torch.testing.assert_close(after[[0, 2, 3]], before[[0, 2, 3]])
    torch.testing.assert_close(actors.get_team(1), team)

    slot = torch.randn(actors.agent_dim)
    actors.set_slot(3, 2, slot)
    torch.testing.assert_close(actors.get_slot(3, 2), slot)
    torch.testing.assert_close(actors.get_slot(3, 0), before[3, :actors.agent_dim])

    pop = actors.flat()
    per = pop.view(P, N_DEF, actors.agent_dim)
    x_e = actors.compose(torch.tensor([3, 0, 1]))
    assert x_e.shape == (actors.dim,)
    torch.testing.assert_close(x_e.view(N_DEF, -1), torch.stack([per[3, 0], per[0, 1], per[1, 2]]))
    many = compose_flat(pop, N_DEF, torch.tensor([[3, 0, 1], [2, 2, 2]]))
    torch.testing.assert_close(many[0], x_e)
    torch.testing.assert_close(many[1], pop[2])
    # a composed team acts like its donors, slot by slot
    actors.set_team(0, x_e)
    obs = torch.randn(5, N_DEF, OBS)
    with torch.no_grad():
        got = actors.forward_team(obs, 0)
        for i, donor in enumerate([3, 0, 1]):
            want = actors(obs.expand(P, 5, N_DEF, OBS))[donor, :, i]
            torch.testing.assert_close(got[:, i], want)


def test_gradients_reach_every_actor():
    actors = _actors(n_teams=1)
    actors(torch.randn(1, 8, N_DEF, OBS)).sum().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in actors.parameters())


def test_critic_shapes_and_equivalence():
    critics = Critics(N_DEF, OBS, LAYERS, WIDTH, generator=torch.Generator().manual_seed(0))
    assert critics.in_dim == N_DEF * (OBS + 5)
    obs, act = torch.randn(9, N_DEF, OBS), torch.rand(9, N_DEF, 5)
    q = critics(obs, act)
    assert q.shape == (9, N_DEF)
    joint = torch.cat([obs.reshape(9, -1), act.reshape(9, -1)], dim=1)
    with torch.no_grad():
        for i in range(N_DEF):
            torch.testing.assert_close(q[:, i], _linear_stack(critics.net, i, None)(joint)[:, 0])
    # per-critic actions: critic i sees agent i's fresh action, the others' buffer actions
    fresh = torch.rand(9, N_DEF, 5)
    mixed = own_action_inputs(act, fresh)
    assert mixed.shape == (N_DEF, 9, N_DEF, 5)
    q_mixed = critics(obs, act, own=fresh)
    for i in range(N_DEF):
        a_i = act.clone()
        a_i[:, i] = fresh[:, i]
        torch.testing.assert_close(q_mixed[:, i], critics(obs, a_i)[:, i])


def test_from_config_shapes():
    scene, net = SceneConfig(n_def=3, n_int=5), NetConfig(layers=5, actor_width=8, critic_width=8)
    actors = TeamActors.from_config(10, scene, net, generator=torch.Generator().manual_seed(0))
    assert actors(torch.zeros(10, 2, 3, 80)).shape == (10, 2, 3, 5)
    assert Critics.from_config(scene, net)(torch.zeros(2, 3, 80), torch.zeros(2, 3, 5)).shape == (2, 3)


def test_soft_update_math_and_frozen_target():
    src = _actors(0)
    tgt = make_target(src)
    assert all(not p.requires_grad for p in tgt.parameters())
    assert torch.equal(tgt.flat(), src.flat())
    old_t = tgt.flat().clone()
    src.load_flat(torch.randn_like(old_t))
    soft_update(tgt, src, 0.25)
    torch.testing.assert_close(tgt.flat(), 0.25 * src.flat() + 0.75 * old_t)
    soft_update(tgt, src, 1.0)
    torch.testing.assert_close(tgt.flat(), src.flat())
    c = Critics(N_DEF, OBS, 3, 8)
    ct = make_target(c)
    c.net.w0.data.add_(1.0)
    soft_update(ct, c, 0.5)
    torch.testing.assert_close(ct.net.w0, c.net.w0 - 0.5)


def _entity(n_def: int, n_int: int, teams: int = 2):
    scene = SceneConfig(n_def=n_def, n_int=n_int)
    net = NetConfig(layers=3, actor_width=16, critic_width=16, encoder="entity", embed_width=8,
                    polar_inputs=True, ego_frame=True, intercept_inputs=True, rel_pos_scale=30.0)
    return scene, net


def _scene_obs(scene, B: int = 6, seed: int = 0) -> torch.Tensor:
    from mrpm_cli.scene import MRPE
    from mrpm_cli import rng

    env = MRPE(scene)
    state, obs = env.reset(rng.train_seeds(seed, 0, B))
    a = torch.rand(B, scene.n_def, 5, generator=torch.Generator().manual_seed(seed))
    for _ in range(20):
        state, obs, _ = env.step(state, a)
    return obs


def test_entity_actor_is_invariant_to_the_order_of_intruder_blocks():
    scene, net = _entity(2, 3)
    actors = TeamActors.from_config(2, scene, net, generator=torch.Generator().manual_seed(0))
    critics = Critics.from_config(scene, net, generator=torch.Generator().manual_seed(1))
    obs = _scene_obs(scene)
    # swap intruder blocks 0 and 2 (agents 2 and 4) in both halves
    blocks = obs.reshape(6, 2, 2, 5, 5).clone()
    swapped = blocks.clone()
    swapped[..., 2, :], swapped[..., 4, :] = blocks[..., 4, :], blocks[..., 2, :]
    swapped = swapped.reshape(6, 2, 50)
    with torch.no_grad():
        torch.testing.assert_close(actors(obs[None].expand(2, -1, -1, -1)),
                                   actors(swapped[None].expand(2, -1, -1, -1)))
        x, fr = actors.inputs(obs)
        xs, frs = actors.inputs(swapped)
        act = torch.rand(6, 2, 5)
        torch.testing.assert_close(critics(x, act, fr), critics(xs, act, frs))


def test_entity_networks_take_other_team_sizes():
    # one actor's weights play in any case; sizes of every part are the same
    scene, net = _entity(2, 3)
    a23 = TeamActors.from_config(1, scene, net, generator=torch.Generator().manual_seed(0))
    s35, _ = _entity(3, 5)
    a35 = TeamActors.from_config(1, s35, net)
    assert a35.agent_dim == a23.agent_dim
    slot0 = a23.get_slot(0, 0)
    for slot in range(3):
        a35.set_slot(0, slot, slot0)
    obs = _scene_obs(s35)
    with torch.no_grad():
        out = a35.forward_team(obs, 0)
    assert out.shape == (6, 3, 5) and torch.isfinite(out).all()
    c23 = Critics.from_config(scene, net)
    c35 = Critics.from_config(s35, net)
    assert sum(p.numel() for p in c23.parameters()) == sum(p.numel() for p in c35.parameters())
    c35.load_state_dict(c23.state_dict())
    x, fr = a35.inputs(obs)
    assert c35(x, torch.rand(6, 3, 5), fr).shape == (6, 3)


def test_mate_times_actor_is_invariant_to_the_order_of_intruders_and_of_mates():
    # a 3v3 actor with the pair encoder: swapping two intruders' blocks, or the two other
    # defenders' blocks of every observation (each defender sees its mates by index), leaves
    # every action as it was
    from dataclasses import replace

    scene, net = _entity(3, 3)
    net = replace(net, mate_times=True)
    actors = TeamActors.from_config(1, scene, net, generator=torch.Generator().manual_seed(0))
    obs = _scene_obs(scene)  # (6, 3, 60): 6 agents of 5 values, two halves
    blocks = obs.reshape(6, 3, 2, 6, 5)
    with torch.no_grad():
        out = actors(obs[None])
        for a, b in ((3, 5), (1, 2)):  # intruders 0 and 2; the two mates
            swapped = blocks.clone()
            swapped[..., a, :], swapped[..., b, :] = blocks[..., b, :], blocks[..., a, :]
            torch.testing.assert_close(actors(swapped.reshape(1, 6, 3, 60)), out)


def test_pair_encoder_sees_which_mate_is_fastest_to_which_intruder():
    # two mates, two intruders, the tokens alike: mate 0 fastest to both intruders, or mate
    # 0 fastest to one and mate 1 to the other. Each intruder token holds only the best mate
    # time (equal in both), so the pooled encoder cannot tell them apart; the pair encoder can.
    from mrpm_cli.policies.networks import StackedEntityNet

    g = torch.Generator().manual_seed(3)
    own, ints, mates = torch.rand(1, 1, 4, generator=g), torch.rand(1, 1, 2, 6, generator=g), \
        torch.rand(1, 1, 2, 5, generator=g)
    run2 = torch.ones(1, 1, 2, dtype=torch.bool)
    one_mate = torch.tensor([[[[0.2, 0.3], [0.9, 0.9]]]])  # edges[j, p]: mate 0 best for both
    each = torch.tensor([[[[0.2, 0.9], [0.9, 0.3]]]])  # the same best per intruder, by two mates
    assert torch.equal(one_mate.amin(2), each.amin(2))
    for pairs in (False, True):
        net = StackedEntityNet(1, 4, 6, 5, 8, 16, 3, 2, generator=torch.Generator().manual_seed(0),
                               per_intruder=3, pairs=pairs)
        with torch.no_grad():
            a, b = (net(own, ints, run2, mates, run2, edges=e) for e in (one_mate, each))
        assert torch.equal(a, b) != pairs  # the same without pairs, different with them


def test_mate_times_actors_take_other_team_sizes():
    from dataclasses import replace

    scene, net = _entity(2, 3)
    net = replace(net, mate_times=True)
    a23 = TeamActors.from_config(1, scene, net, generator=torch.Generator().manual_seed(0))
    for n_def, n_int in ((3, 5), (1, 2)):  # 1v2: no mates, no pairs
        s, _ = _entity(n_def, n_int)
        other = TeamActors.from_config(1, s, net)
        assert other.agent_dim == a23.agent_dim
        for slot in range(n_def):
            other.set_slot(0, slot, a23.get_slot(0, 0))
        with torch.no_grad():
            out = other.forward_team(_scene_obs(s), 0)
        assert out.shape == (6, n_def, 5) and torch.isfinite(out).all()
    plain = TeamActors.from_config(1, scene, _entity(2, 3)[1])
    assert a23.agent_dim > plain.agent_dim  # the pair rounds' weights


def test_entity_critic_sees_the_other_defenders_commands_in_its_own_frame():
    # critic i's value changes with defender j's action, and the actor update's fresh own
    # action replaces only critic i's own
    scene, net = _entity(2, 3)
    critics = Critics.from_config(scene, net, generator=torch.Generator().manual_seed(1))
    obs = _scene_obs(scene)
    x, fr = TeamActors.from_config(1, scene, net).inputs(obs)
    act = torch.rand(6, 2, 5, generator=torch.Generator().manual_seed(3))
    other = act.clone()
    other[:, 1] = 1 - other[:, 1]
    with torch.no_grad():
        q, q2 = critics(x, act, fr), critics(x, other, fr)
        assert (q[:, 0] != q2[:, 0]).all()  # defender 1's action reaches critic 0
        fresh = torch.rand(6, 2, 5, generator=torch.Generator().manual_seed(4))
        mixed = critics(x, act, fr, own=fresh)
        for i in range(2):
            a_i = act.clone()
            a_i[:, i] = fresh[:, i]
            torch.testing.assert_close(mixed[:, i], critics(x, a_i, fr)[:, i])
