"""The ring replay buffer of whole multi-agent transitions."""

import pytest
import torch

from mrpm_cli.learners.buffer import Batch, ReplayBuffer

N_DEF, OBS = 3, 4


def _transitions(start: int, T: int) -> dict[str, torch.Tensor]:
    """Transitions whose every value encodes (row id, agent), to check alignment."""
    ids = torch.arange(start, start + T, dtype=torch.float32)
    agent = torch.arange(N_DEF, dtype=torch.float32)
    base = ids[:, None] * 10 + agent  # (T, n_def)
    return {"inputs": base[..., None].expand(T, N_DEF, OBS).clone(),
            "actions": base[..., None].expand(T, N_DEF, 5).clone() + 0.5,
            "rewards": base.clone(),
            "next_inputs": base[..., None].expand(T, N_DEF, OBS).clone() + 1000,
            "done": ((base.long() + ids[:, None].long()) % 7 == 0).float(),
            "mask": (base.long() % 2).float()}


def test_ring_keeps_the_newest_transitions():
    buf = ReplayBuffer(10, N_DEF, OBS)
    buf.add(Batch(**_transitions(0, 6)))
    assert len(buf) == 6
    buf.add(Batch(**_transitions(6, 7)))  # wraps: 13 added, the newest 10 kept
    assert len(buf) == 10 and buf.ptr == 3 and buf.added == 13
    ids = sorted((buf.rewards[:, 0] / 10).long().tolist())
    assert ids == list(range(3, 13))
    buf.add(Batch(**_transitions(100, 25)))  # more than capacity in one call
    ids = sorted((buf.rewards[:, 0] / 10).long().tolist())
    assert ids == list(range(115, 125)) and len(buf) == 10


def test_samples_are_aligned_across_agents_and_fields():
    buf = ReplayBuffer(50, N_DEF, OBS)
    buf.add(Batch(**_transitions(0, 40)))
    b = buf.sample(64, torch.Generator().manual_seed(0))
    assert isinstance(b, Batch)
    assert b.inputs.shape == (64, N_DEF, OBS) and b.actions.shape == (64, N_DEF, 5)
    assert b.rewards.shape == b.mask.shape == (64, N_DEF) and b.done.shape == (64, N_DEF)
    ids = (b.rewards[:, 0] / 10).floor()
    agent = torch.arange(N_DEF, dtype=torch.float32)
    want = ids[:, None] * 10 + agent
    torch.testing.assert_close(b.rewards, want)
    torch.testing.assert_close(b.inputs[..., 0], want)
    torch.testing.assert_close(b.actions[..., 0], want + 0.5)
    torch.testing.assert_close(b.next_inputs[..., 0], want + 1000)
    torch.testing.assert_close(b.done, ((want.long() + ids[:, None].long()) % 7 == 0).float())
    torch.testing.assert_close(b.mask, (want.long() % 2).float())  # masks preserved
    assert ((b.mask == 0) | (b.mask == 1)).all() and (b.mask == 0).any()


def test_sampling_is_seeded_and_empty_buffer_refuses():
    buf = ReplayBuffer(20, N_DEF, OBS)
    with pytest.raises(ValueError):
        buf.sample(4, torch.Generator().manual_seed(0))
    buf.add(Batch(**_transitions(0, 20)))
    a = buf.sample(16, torch.Generator().manual_seed(1))
    b = buf.sample(16, torch.Generator().manual_seed(1))
    assert a.frame is None and a.next_frame is None  # a buffer without ego frames
    assert all(torch.equal(getattr(a, k), getattr(b, k)) for k in
               ("inputs", "actions", "rewards", "next_inputs", "done", "mask", "horizon"))


def test_shapes_are_checked():
    buf = ReplayBuffer(20, N_DEF, OBS)
    t = _transitions(0, 5)
    t["mask"] = t["mask"][:, :2]
    with pytest.raises(ValueError):
        buf.add(Batch(**t))


def test_state_dict_round_trip():
    buf = ReplayBuffer(10, N_DEF, OBS)
    buf.add(Batch(**_transitions(0, 13)))
    state = buf.state_dict()
    other = ReplayBuffer(10, N_DEF, OBS)
    other.load_state_dict(state)
    assert (len(other), other.ptr, other.added) == (10, buf.ptr, 13)
    for name in ("inputs", "actions", "rewards", "next_inputs", "done", "mask", "horizon"):
        assert torch.equal(getattr(other, name), getattr(buf, name))
    assert (other.horizon == 1).all()  # add() without a horizon: one-step rows
    # a checkpoint of another layout (here: raw observations, before stored inputs) is refused
    old = {("obs" if k == "inputs" else k): v for k, v in state.items()}
    with pytest.raises(ValueError, match="no inputs"):
        ReplayBuffer(10, N_DEF, OBS).load_state_dict(old)
    # a partly filled buffer, and continuing to add after loading
    part = ReplayBuffer(10, N_DEF, OBS)
    part.add(Batch(**_transitions(0, 4)))
    again = ReplayBuffer(10, N_DEF, OBS)
    again.load_state_dict(part.state_dict())
    part.add(Batch(**_transitions(4, 9)))
    again.add(Batch(**_transitions(4, 9)))
    assert torch.equal(part.inputs, again.inputs) and again.ptr == part.ptr == 3
    with pytest.raises(ValueError):
        ReplayBuffer(11, N_DEF, OBS).load_state_dict(state)


def test_frames_are_stored_with_an_ego_frame_and_only_then():
    buf = ReplayBuffer(8, N_DEF, OBS, frame_dim=2)
    t = _transitions(0, 5)
    with pytest.raises(ValueError, match="frame"):
        buf.add(Batch(**t))
    frame = t["rewards"][..., None].expand(5, N_DEF, 2).clone()
    buf.add(Batch(**t, frame=frame, next_frame=frame + 1))
    b = buf.sample(32, torch.Generator().manual_seed(0))
    torch.testing.assert_close(b.frame[..., 0], b.rewards)  # aligned with the row
    torch.testing.assert_close(b.next_frame, b.frame + 1)
    with pytest.raises(ValueError, match="frame"):
        ReplayBuffer(8, N_DEF, OBS).add(Batch(**t, frame=frame, next_frame=frame))
