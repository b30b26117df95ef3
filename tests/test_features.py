"""Network input transforms (policies/features.py) on hand-built observations."""

import pytest
import torch

from mrpm_cli.config import NetConfig, SceneConfig
from mrpm_cli.policies.features import ObservationFeatures
from mrpm_cli.policies.networks import Critics, TeamActors, make_target


def _obs_1v3(now: list, before: list) -> torch.Tensor:
    """One 1v3 observation: own block, then the 3 intruder blocks [x, y, vx, vy, Run] given
    as (x, y, run) per half; velocities are the slot number so that blocks can be told apart."""
    halves = []
    for blocks in (before, now):
        half = [[0.5, 0.5, 0.0, 0.0, 1.0]]
        for slot, (x, y, run) in enumerate(blocks, start=1):
            half.append([x, y, float(slot), -float(slot), run])
        halves.append(half)
    return torch.tensor(halves).reshape(40)


def test_rel_pos_scale_multiplies_only_relative_positions():
    f = ObservationFeatures(2, 3, rel_pos_scale=30.0)
    obs = torch.ones(50)
    expected = [30.0 if (i % 25) >= 5 and i % 5 < 2 else 1.0 for i in range(50)]
    assert f(obs).tolist() == expected  # e.g. index 5, 6 (agent 1's x, y), 30, 31 scaled
    assert ObservationFeatures(2, 3).is_identity and not f.is_identity


def test_sort_orders_intruders_nearest_first_and_done_last():
    # now: I1 at distance 5, I2 done (zeros, Run 0), I3 at distance 2 -> order I3, I1, I2;
    # the previous half follows the same order, whatever its own distances
    now = [(3.0, 4.0, 1.0), (0.0, 0.0, 0.0), (0.0, 2.0, 1.0)]
    before = [(1.0, 0.0, 1.0), (9.0, 9.0, 1.0), (7.0, 7.0, 1.0)]
    out = ObservationFeatures(1, 3, sort_intruders=True)(_obs_1v3(now, before)).reshape(2, 4, 5)
    assert out[:, 1:, 2].tolist() == [[3.0, 1.0, 2.0], [3.0, 1.0, 2.0]]  # slot numbers
    assert out[1, 1, :2].tolist() == [0.0, 2.0] and out[0, 1, :2].tolist() == [7.0, 7.0]
    assert out[:, 0].tolist() == [[0.5, 0.5, 0.0, 0.0, 1.0]] * 2  # own block untouched


def test_polar_appends_distance_and_unit_direction_per_other_agent():
    now = [(3.0, 4.0, 1.0), (0.0, 0.0, 0.0), (0.0, -2.0, 1.0)]
    before = [(1.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, -2.0, 1.0)]
    f = ObservationFeatures(1, 3, rel_pos_scale=2.0, polar_inputs=True)
    out = f(_obs_1v3(now, before))
    assert f.out_dim == 40 + 2 * 3 * 3 and out.shape == (58,)
    polar = out[40:].reshape(2, 3, 3)  # (half, other agent, [dist, ux, uy])
    torch.testing.assert_close(polar, torch.tensor([
        [[2.0, 1.0, 0.0], [0.0, 0.0, 0.0], [4.0, 0.0, -1.0]],
        [[10.0, 0.6, 0.8], [0.0, 0.0, 0.0], [4.0, 0.0, -1.0]]]))


def test_sorted_actor_ignores_the_order_of_intruder_slots():
    scene = SceneConfig(n_def=2, n_int=3)
    net = NetConfig(layers=3, actor_width=8, critic_width=8, rel_pos_scale=30.0,
                    sort_intruders=True, polar_inputs=True)
    actors = TeamActors.from_config(2, scene, net, generator=torch.Generator().manual_seed(0))
    blocks = torch.rand(2, 6, 2, 2, 5, 5)  # (team, B, def, half, agent, value)
    blocks[..., 4] = 1.0  # every agent running ...
    blocks[:, :3, :, :, 3] = 0.0  # ... but intruder 2 done (a zero block) in half the episodes
    obs = blocks.reshape(2, 6, 2, 50)
    swapped = blocks[..., [0, 1, 4, 2, 3], :].reshape(2, 6, 2, 50)  # intruders permuted
    with torch.no_grad():
        torch.testing.assert_close(actors(swapped), actors(obs))


@pytest.mark.parametrize("options", [dict(rel_pos_scale=30.0),
                                     dict(rel_pos_scale=30.0, sort_intruders=True, polar_inputs=True)])
def test_networks_with_features_equal_plain_networks_on_transformed_inputs(options):
    scene = SceneConfig(n_def=2, n_int=3)
    net = NetConfig(layers=3, actor_width=8, critic_width=8, **options)
    feats = ObservationFeatures.from_config(2, 3, net)
    actors = TeamActors.from_config(3, scene, net, generator=torch.Generator().manual_seed(0))
    critics = Critics.from_config(scene, net, generator=torch.Generator().manual_seed(1))
    plain_a = TeamActors(3, 2, feats.out_dim, 3, 8)
    plain_a.load_flat(actors.flat())
    plain_c = Critics(2, feats.out_dim, 3, 8)
    plain_c.load_state_dict(critics.state_dict())  # no buffers: the transform is not state
    obs, act = torch.rand(3, 7, 2, 50), torch.rand(7, 2, 5)
    with torch.no_grad():
        torch.testing.assert_close(actors(obs), plain_a(feats(obs)))
        torch.testing.assert_close(actors.forward_team(obs[1], 1), plain_a.forward_team(feats(obs[1]), 1))
        torch.testing.assert_close(critics(obs[0], act), plain_c(feats(obs[0]), act))
    assert make_target(actors).features is not None


def test_identity_features_leave_the_networks_plain():
    scene = SceneConfig(n_def=2, n_int=3)
    actors = TeamActors.from_config(1, scene, NetConfig(layers=3, actor_width=8, critic_width=8))
    assert actors.features is None and actors.mlp.dims[0] == 50
