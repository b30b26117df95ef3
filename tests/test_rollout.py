"""play(compact=True) drops finished episodes from the batch; the outcomes must not change."""

import torch

from mrpm_cli import rng
from mrpm_cli.config import build_config
from mrpm_cli.policies.scripted import make_scripted
from mrpm_cli.scene import MRPE
from mrpm_cli.scene.rollout import play

FIELDS = ("seeds", "success", "damaged_intruders", "arrived_intruders", "surviving_defenders",
          "completion_time", "team_fitness", "member_fitness")


def test_compacted_batch_gives_the_same_episodes():
    cfg = build_config("3v5", None, ["reward.variant=ur"])
    env = MRPE(cfg.scene, torch.device("cpu"))
    policy = make_scripted("greedy", cfg.scene)
    seeds = rng.eval_seeds(0, 0, 96, torch.device("cpu"))
    plain = play(env, policy, seeds, cfg.reward, keep_terms=True)
    packed = play(env, policy, seeds, cfg.reward, keep_terms=True, compact=True)
    ends = plain.final_state.end_step
    assert ends.min() < ends.max()  # episodes end at different steps, so rows were dropped
    for name in FIELDS:
        assert torch.equal(getattr(plain, name), getattr(packed, name)), name
    # r_usu on a smaller batch may round differently in the last bit (float32 reductions)
    for name in ("team_reward_full", "team_reward"):
        torch.testing.assert_close(getattr(plain, name), getattr(packed, name), rtol=1e-6,
                                   atol=1e-4)
    for name, a in plain.terms._asdict().items():
        torch.testing.assert_close(a, getattr(packed.terms, name), rtol=0, atol=1e-6)
    for name, a in plain.final_state.__dict__.items():
        if name != "step":
            assert torch.equal(a, getattr(packed.final_state, name)), name


def test_batches_played_side_by_side_give_the_same_episodes():
    # `mrpm evaluate --threads 2` plays two batches at once, one thread each; assign
    # remembers its last step, so each worker gets a policy of its own
    from dataclasses import replace

    from mrpm_cli.evaluation import evaluate_policy, scripted_policy

    cfg = build_config("2v3")
    cfg = replace(cfg, eval=replace(cfg.eval, batch_size=12))
    made = []

    def make_policy(env):
        made.append(scripted_policy("assign", cfg))
        return made[-1]

    threads = torch.get_num_threads()
    one = evaluate_policy(cfg, make_policy, 40, 3, torch.device("cpu"), quiet=True)[1]
    two = evaluate_policy(cfg, make_policy, 40, 3, torch.device("cpu"), quiet=True, workers=2)[1]
    assert len(made) == 3 and torch.get_num_threads() == threads
    for name, col in one.items():
        assert (col == two[name]).all(), name


def test_play_runs_in_inference_mode_and_its_results_feed_autograd_once_copied():
    # no autograd bookkeeping in the rollout (issue 43); a learner that trains on what was
    # played reads it through ops that make normal tensors (index, stack, clone)
    cfg = build_config("smoke")
    env = MRPE(cfg.scene, torch.device("cpu"))
    seen = []

    def policy(state, obs):
        seen.append(torch.is_inference_mode_enabled())
        return torch.full((obs.shape[0], cfg.scene.n_def, 5), 0.5)

    res = play(env, policy, rng.train_seeds(0, 0, 4), cfg.reward, record=True)
    assert seen and all(seen) and res.record.obs.is_inference()
    w = torch.ones(res.record.obs.shape[-1], requires_grad=True)
    (res.record.obs[:, 0].clone() @ w).sum().backward()
    assert w.grad is not None
