"""Network input transforms (policies/features.py) on hand-built observations."""

import pytest
import torch

from mrpm_cli.config import ConfigError, NetConfig, SceneConfig
from mrpm_cli.policies.features import ObservationFeatures
from mrpm_cli.policies.frames import clipped_command, rotate
from mrpm_cli.policies.intercept import accel_to_action
from mrpm_cli.scene.geometry import clip_norm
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
                                     dict(rel_pos_scale=30.0, sort_intruders=True, polar_inputs=True),
                                     dict(sort_intruders=True, intercept_inputs=True)])
def test_networks_with_features_equal_plain_networks_on_transformed_inputs(options):
    scene = SceneConfig(n_def=2, n_int=3)
    net = NetConfig(layers=3, actor_width=8, critic_width=8, **options)
    feats = ObservationFeatures.from_config(scene, net)
    actors = TeamActors.from_config(3, scene, net, generator=torch.Generator().manual_seed(0))
    critics = Critics.from_config(scene, net, generator=torch.Generator().manual_seed(1))
    plain_a = TeamActors(3, 2, feats.out_dim, 3, 8)
    plain_a.load_flat(actors.flat())
    obs = torch.rand(3, 7, 2, 50)
    with torch.no_grad():
        torch.testing.assert_close(actors(obs), plain_a(feats(obs)))
        torch.testing.assert_close(actors.forward_team(obs[1], 1), plain_a.forward_team(feats(obs[1]), 1))
        torch.testing.assert_close(actors.act(*feats.inputs(obs)), actors(obs))  # inputs made once
    assert critics.in_dim == 2 * (feats.out_dim + 5)  # critics read the same inputs
    assert make_target(actors).features is not None


def test_identity_features_leave_the_networks_plain():
    scene = SceneConfig(n_def=2, n_int=3)
    actors = TeamActors.from_config(1, scene, NetConfig(layers=3, actor_width=8, critic_width=8))
    assert actors.features is None and actors.net.dims[0] == 50


def _obs_1v2_ego() -> torch.Tensor:
    """1v2, both halves alike: the defender at (0.6, 0.5) moving (0.1, 0); intruder 1 at
    relative (0, 0.1), moving (0, -0.2), the nearest; intruder 2 at relative (0.3, 0)."""
    half = [0.6, 0.5, 0.1, 0.0, 1.0, 0.0, 0.1, 0.0, -0.2, 1.0, 0.3, 0.0, 0.0, 0.0, 1.0]
    return torch.tensor(half + half)


def test_ego_frame_by_hand():
    # nearest intruder straight up: the ego x axis is world +y, the ego y axis world -x
    f = ObservationFeatures(1, 2, ego_frame=True)
    obs = _obs_1v2_ego()
    assert f.frame(obs).tolist() == [0.0, 1.0]
    out = f(obs).reshape(2, 3, 5)[1]
    expected = [[0.0, -0.1, 0.0, -0.1, 1.0],  # own position relative to the centre, velocity
                [0.1, 0.0, -0.2, 0.0, 1.0],  # the intruder ahead, coming closer
                [0.0, -0.3, 0.0, 0.0, 1.0]]
    torch.testing.assert_close(out, torch.tensor(expected))
    # "full thrust along ego x" is full thrust toward the intruder: world up
    toward = torch.tensor([0.0, 0.0, 0.0, 1.0, 0.3])
    world = f.commands.to_world(toward, f.frame(obs))
    torch.testing.assert_close(world, torch.tensor([1.0, 0.0, 0.0, 0.0, 0.3]))
    torch.testing.assert_close(f.commands.to_ego(world, f.frame(obs)), toward)
    # the own position is taken from the region's centre, wherever the preset puts it
    off = ObservationFeatures.from_config(SceneConfig(n_def=1, n_int=2, center=(60.0, 100.0)),
                                          NetConfig(ego_frame=True))
    torch.testing.assert_close(off(obs).reshape(2, 3, 5)[1, 0, :2], torch.tensor([0.0, -0.3]))
    # no running intruder: the world frame
    obs[5:] = 0.0
    obs[15:20] = obs[:5]
    assert f.frame(obs).tolist() == [1.0, 0.0]


@pytest.mark.parametrize("velocity_commands,intercept", [(False, False), (True, False), (False, True)])
def test_ego_features_do_not_change_when_the_scene_turns(velocity_commands, intercept):
    # turning every position about the centre and every velocity by one angle leaves the
    # ego inputs unchanged and turns the world action by that angle
    scene = SceneConfig(n_def=2, n_int=3)
    net = NetConfig(layers=3, actor_width=8, critic_width=8, rel_pos_scale=30.0,
                    sort_intruders=True, polar_inputs=True, ego_frame=True,
                    velocity_commands=velocity_commands, intercept_inputs=intercept)
    f = ObservationFeatures.from_config(scene, net)
    actors = TeamActors.from_config(1, scene, net, generator=torch.Generator().manual_seed(0))
    blocks = torch.rand(6, 2, 2, 5, 5) - 0.5  # (B, def, half, agent, value)
    blocks[..., 4] = 1.0
    blocks[..., 0, :2] += 0.5  # own positions inside the arena
    c, s = 0.6, 0.8  # a turn by about 53 degrees
    turn = lambda v: torch.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)
    turned = blocks.clone()
    turned[..., 2:4] = turn(blocks[..., 2:4])
    turned[..., 1:, :2] = turn(blocks[..., 1:, :2])
    turned[..., 0, :2] = turn(blocks[..., 0, :2] - 0.5) + 0.5
    obs, obs_t = blocks.reshape(6, 2, 50), turned.reshape(6, 2, 50)
    torch.testing.assert_close(f(obs_t), f(obs), atol=1e-5, rtol=0)
    with torch.no_grad():
        a, a_t = actors.forward_team(obs, 0), actors.forward_team(obs_t, 0)
    cmd = lambda a: torch.stack([a[..., 3] - a[..., 2], a[..., 0] - a[..., 1]], -1)
    torch.testing.assert_close(cmd(a_t), turn(cmd(a)), atol=1e-5, rtol=0)


@pytest.mark.parametrize("velocity_commands", [False, True])
def test_ego_networks_equal_plain_networks_on_ego_inputs_and_commands(velocity_commands):
    scene = SceneConfig(n_def=2, n_int=3)
    net = NetConfig(layers=3, actor_width=8, critic_width=8, sort_intruders=True,
                    polar_inputs=True, ego_frame=True, velocity_commands=velocity_commands)
    f = ObservationFeatures.from_config(scene, net)
    actors = TeamActors.from_config(2, scene, net, generator=torch.Generator().manual_seed(0))
    plain_a = TeamActors(2, 2, f.out_dim, 3, 8)
    plain_a.load_flat(actors.flat())
    obs = torch.rand(2, 7, 2, 50)
    frame = f.frame(obs)
    x, frame_again = f.inputs(obs)
    torch.testing.assert_close(frame_again, frame)
    with torch.no_grad():
        torch.testing.assert_close(actors(obs), f.commands.to_world(plain_a(f(obs)), frame))
        torch.testing.assert_close(actors.act(x[1:], frame[1:], slice(1, 2))[0], actors(obs)[1])


def test_velocity_commands_by_hand():
    # 1v2, nearest intruder straight up (ego x = world +y); v_max 12, dt 0.1, a_max 4: gain 30
    scene = SceneConfig(n_def=1, n_int=2, def_v_max=12.0, dt=0.1, def_a_max=4.0)
    f = ObservationFeatures.from_config(scene, NetConfig(ego_frame=True, velocity_commands=True))
    assert f.commands.velocity_gain == pytest.approx(30.0)
    obs = _obs_1v2_ego()
    obs[17:19] = torch.tensor([0.5, 0.0])  # own velocity now: 6 units/s along world +x
    assert f.frame(obs).tolist() == [0.0, 1.0, 0.5, 0.0]
    # "full speed toward the intruder" from (6, 0): dv = (0, 12) - (6, 0), full thrust along
    # (-6, 12) / |.| = (-0.447, 0.894): up 0.894, left 0.447
    toward = torch.tensor([0.0, 0.0, 0.0, 1.0, 0.3])
    torch.testing.assert_close(f.commands.to_world(toward, f.frame(obs)),
                               torch.tensor([0.8944272, 0.0, 0.4472136, 0.0, 0.3]))
    # "hold still": no command, full braking against the own velocity
    hold = torch.tensor([0.5, 0.5, 0.5, 0.5, 0.0])
    torch.testing.assert_close(f.commands.to_world(hold, f.frame(obs)),
                               torch.tensor([0.0, 0.0, 1.0, 0.0, 0.0]))
    # near the commanded velocity the control is proportional: (0, 0.99) -> up 30 * 0.01
    obs[17:19] = torch.tensor([0.0, 0.99])
    torch.testing.assert_close(f.commands.to_world(toward, f.frame(obs)),
                               torch.tensor([0.3, 0.0, 0.0, 0.0, 0.3]))


def test_velocity_commands_equal_scripted_velocity_control():
    # the world action is the scripted defenders' velocity control toward c v_max
    scene = SceneConfig(n_def=2, n_int=3)
    f = ObservationFeatures.from_config(scene, NetConfig(ego_frame=True, velocity_commands=True))
    blocks = torch.rand(64, 2, 2, 5, 5) - 0.5
    blocks[..., 4] = 1.0
    obs, actions = blocks.reshape(64, 2, 50), torch.rand(64, 2, 5)
    frame = f.frame(obs)
    vel = obs[..., 27:29] * scene.def_v_max  # current half, own block, vx vy (world units)
    c = rotate(clipped_command(actions), frame, +1)
    acc = clip_norm((c * scene.def_v_max - vel) / scene.dt, scene.def_a_max)
    expected = accel_to_action(acc, scene.def_a_max)[..., :4]
    torch.testing.assert_close(f.commands.to_world(actions, frame)[..., :4], expected,
                               atol=1e-6, rtol=0)


def test_velocity_commands_need_the_ego_frame():
    with pytest.raises(ConfigError, match="velocity_commands needs net.ego_frame"):
        NetConfig(velocity_commands=True).validate()
    with pytest.raises(ValueError, match="ego frame"):
        ObservationFeatures(1, 1, velocity_gain=30.0)


def _obs_2v2_intercept(mate_running: bool = True) -> torch.Tensor:
    """2v2 in the default scene (b_c 200, v_max,def 12), both halves alike: this defender at
    the centre (100, 100) flying (12, 0); the other at (160, 148) at rest; intruder 1 done;
    intruder 2 at rest at (160, 100)."""
    mate = [0.3, 0.24, -1.0, 0.0, 1.0] if mate_running else [0.0] * 5
    half = [0.5, 0.5, 1.0, 0.0, 1.0] + mate + [0.0] * 5 + [0.3, 0.0, -1.0, 0.0, 1.0]
    return torch.tensor(half + half)


@pytest.mark.parametrize("sort", [False, True])
def test_intercept_inputs_by_hand(sort):
    # intruder 2, 60 ahead of this defender, which already flies at it at top speed: 60 / 12
    # = 5 s. The other defender, at rest 48 away, loses 12^2 / (2 * 4) = 18 turning up to
    # speed: 12 t - 18 = 48, t = 5.5 s. The intruder is 60 from the centre: (60 - 12) / 6
    # = 8 s to the region's edge. The done intruder is "never": T / 10 = 3.
    scene = SceneConfig(n_def=2, n_int=2)
    f = ObservationFeatures.from_config(scene, NetConfig(sort_intruders=sort, intercept_inputs=True))
    assert f.out_dim == 40 + 2 * 3
    times = f(_obs_2v2_intercept())[40:].reshape(2, 3)
    done, running = [3.0, 3.0, 3.0], [0.5, 0.55, 0.8]
    torch.testing.assert_close(times, torch.tensor([running, done] if sort else [done, running]))
    # a done defender cannot intercept either
    times = f(_obs_2v2_intercept(mate_running=False))[40:].reshape(2, 3)
    torch.testing.assert_close(times[0 if sort else 1], torch.tensor([0.5, 3.0, 0.8]))


def test_intercept_inputs_do_not_change_in_the_ego_frame():
    scene = SceneConfig(n_def=2, n_int=2)
    obs = _obs_2v2_intercept()
    plain = ObservationFeatures.from_config(scene, NetConfig(intercept_inputs=True))
    ego = ObservationFeatures.from_config(scene, NetConfig(intercept_inputs=True, ego_frame=True))
    torch.testing.assert_close(ego(obs)[40:], plain(obs)[40:])


@pytest.mark.parametrize("intercept", [False, True])
def test_token_layout_is_the_flat_inputs_rearranged(intercept):
    # the entity encoder's layout holds the same values as the flat one, token by token, and
    # its tokens are views of it
    scene = SceneConfig(n_def=3, n_int=4)
    kw = dict(sort_intruders=True, polar_inputs=True, ego_frame=True, intercept_inputs=intercept)
    flat = ObservationFeatures.from_config(scene, NetConfig(**kw))
    tok = ObservationFeatures.from_config(scene, NetConfig(encoder="entity", **kw))
    obs = torch.rand(6, 3, 70)
    obs[..., 4::5] = (obs[..., 4::5] > 0.3).float()  # Run flags
    a, b = flat.tokens(flat(obs)), tok.tokens(tok(obs))
    for x, y in zip(a, b):
        torch.testing.assert_close(x, y)
    assert tok.out_dim == 10 + 4 * tok.int_dim + 2 * tok.mate_dim
    assert tok.int_dim == 16 + (3 if intercept else 0) and tok.mate_dim == 16


def test_intruder_tokens_by_hand():
    # the 2v2 scene of test_intercept_inputs_by_hand: intruder 2's token ends in this
    # defender's time 0.5, the other's 0.55 (the best of one) and the arrival 0.8
    scene = SceneConfig(n_def=2, n_int=2)
    f = ObservationFeatures.from_config(scene, NetConfig(encoder="entity", intercept_inputs=True))
    own, ints, int_run, mates, mate_run = f.tokens(f(_obs_2v2_intercept()))
    assert int_run.tolist() == [False, True] and mate_run.tolist() == [True]
    torch.testing.assert_close(ints[1, -3:], torch.tensor([0.5, 0.55, 0.8]))
    torch.testing.assert_close(own, torch.tensor([0.5, 0.5, 1.0, 0.0, 1.0] * 2))


def test_mate_times_by_hand():
    # the same 2v2 scene: the other defender needs 5.5 s (0.55) for intruder 2 and never
    # (T / 10 = 3) for the done intruder 1; the tokens are those without mate times
    scene = SceneConfig(n_def=2, n_int=2)
    kw = dict(encoder="entity", intercept_inputs=True)
    f = ObservationFeatures.from_config(scene, NetConfig(mate_times=True, **kw))
    plain = ObservationFeatures.from_config(scene, NetConfig(**kw))
    x = f(_obs_2v2_intercept())
    assert f.out_dim == plain.out_dim + 1 * 2
    torch.testing.assert_close(f.edges(x), torch.tensor([[3.0, 0.55]]))
    for a, b in zip(f.tokens(x), plain.tokens(plain(_obs_2v2_intercept()))):
        torch.testing.assert_close(a, b)
    assert plain.edges(plain(_obs_2v2_intercept())) is None
    # a done defender cannot intercept
    x = f(_obs_2v2_intercept(mate_running=False))
    torch.testing.assert_close(f.edges(x), torch.tensor([[3.0, 3.0]]))


def test_mate_times_are_the_flat_inputs_columns_of_the_other_defenders():
    # with intruders sorted nearest first, edges[j, p] is the flat layout's time of mate j
    # (the (j + 1)-th defender column) for the intruder at place p
    scene = SceneConfig(n_def=3, n_int=4)
    kw = dict(sort_intruders=True, polar_inputs=True, ego_frame=True, intercept_inputs=True)
    flat = ObservationFeatures.from_config(scene, NetConfig(**kw))
    tok = ObservationFeatures.from_config(scene, NetConfig(encoder="entity", mate_times=True, **kw))
    obs = torch.rand(6, 3, 70)
    obs[..., 4::5] = (obs[..., 4::5] > 0.3).float()  # Run flags
    times = flat(obs)[..., -4 * 4:].unflatten(-1, (4, 4))  # (..., intruder place, own/mates/arrival)
    torch.testing.assert_close(tok.edges(tok(obs)), times[..., 1:3].transpose(-1, -2))


def test_mate_times_need_the_entity_encoder_and_intercept_inputs():
    from mrpm_cli.config import ConfigError

    for net in (NetConfig(mate_times=True, intercept_inputs=True),
                NetConfig(mate_times=True, encoder="entity")):
        with pytest.raises(ConfigError, match="net.mate_times needs"):
            net.validate()


@pytest.mark.slow
def test_compiled_inputs_equal_eager_ones():
    # torch.compile of the input transform (train.compile) gives the eager numbers
    from mrpm_cli.scene import MRPE
    from mrpm_cli import rng

    scene = SceneConfig(n_def=2, n_int=3)
    net = NetConfig(encoder="entity", sort_intruders=True, polar_inputs=True, ego_frame=True,
                    velocity_commands=True, intercept_inputs=True, rel_pos_scale=30.0)
    eager = ObservationFeatures.from_config(scene, net)
    compiled = ObservationFeatures.from_config(scene, net)
    compiled.compile_inputs()
    env = MRPE(scene)
    state, obs = env.reset(rng.train_seeds(0, 0, 64))
    for batch in (64, 17):  # another batch size: no recompile, same numbers
        for _ in range(30):
            state, obs, _ = env.step(state, torch.rand(64, 2, 5))
        (x, f), (xc, fc) = eager.inputs(obs[:batch]), compiled.inputs(obs[:batch])
        torch.testing.assert_close(xc, x, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(fc, f, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("encoder", ["mlp", "entity"])
def test_scene_observations_give_the_inputs_of_their_contiguous_copy(encoder):
    # the scene stores observations value-major, (10N, n_def, B); the inputs read that
    # storage in place (rows in storage order) and must give the same bits, frames
    # included, as from a plain contiguous (B, n_def, 10N) copy, and the actors the same
    # actions
    from mrpm_cli.scene import MRPE
    from mrpm_cli import rng

    scene = SceneConfig(n_def=2, n_int=3)
    net = NetConfig(encoder=encoder, sort_intruders=True, polar_inputs=True, ego_frame=True,
                    velocity_commands=True, intercept_inputs=True, rel_pos_scale=30.0)
    f = ObservationFeatures.from_config(scene, net)
    actors = TeamActors.from_config(2, scene, net, features=f,
                                    generator=torch.Generator().manual_seed(0))
    env = MRPE(scene)
    state, obs = env.reset(rng.train_seeds(0, 0, 32))
    for _ in range(20):
        state, obs, _ = env.step(state, torch.rand(32, 2, 5))
    assert obs.permute(2, 1, 0).is_contiguous()  # the scene's value-major storage
    plain = obs.contiguous()
    (x, fr), (xp, frp) = f.inputs(obs), f.inputs(plain)
    assert torch.equal(x, xp) and torch.equal(fr, frp)
    assert torch.equal(f.intruder_ranks(obs), f.intruder_ranks(plain))
    assert torch.equal(f(plain, frame=fr), xp)  # a frame from the other layout
    teams = obs.reshape(2, 16, 2, -1)  # two teams' episodes, team-major
    assert torch.equal(actors(teams), actors(teams.contiguous()))
