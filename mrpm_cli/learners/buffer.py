"""A preallocated ring replay buffer of whole multi-agent transitions (MADDPG, Eqs. 9-10).

Row k of every array is one scene step of one episode for all n_def defenders at once, so
sampling a row samples every agent at the same index (the centralised critics need the
joint observation and action of one step). Rows hold the *network inputs* of each
observation (``policies/features.py``), computed once when the step was played, so an
update is its networks' matrix products and nothing else:

    inputs       (N, n_def, F)   features(o_i^t): what actors and critics read
    actions      (N, n_def, 5)   a_i^t as played (exploration noise included), in the frame
                                 the critics see it (the ego frame under ``net.ego_frame``)
    rewards      (N, n_def)      r_i^t (summed over ``maddpg.n_step`` steps)
    next_inputs  (N, n_def, F)   features(o_i^{t+m})
    done         (N, n_def)      1 where defender i's episode *terminated* within the m
                                 steps (damaged, or every intruder done); 0 at a time-limit
                                 cut, so the TD target still bootstraps there
    mask         (N, n_def)      1 for a defender running at t, 0 for a dead one; its
                                 actor and critic losses are masked out
    horizon      (N,)            m, the steps from inputs to next_inputs: the TD target
                                 bootstraps with gamma^m (``returns.py``)
    frame, next_frame (N, n_def, fd)  each defender's ego frame at t and t+m (fd = 2, 4 with
                                 velocity commands, 0 without an ego frame): the actor's
                                 command goes through it to become the played action

Steps after an episode ended are not transitions: the caller leaves them out. Memory is
4 bytes per value: about N * n_def * (2 F + 2 fd + 8) * 4 bytes.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import torch

__all__ = ["Batch", "ReplayBuffer"]

Tensor = torch.Tensor


@dataclass(frozen=True)
class Batch:
    """Transitions, every agent at the same indices (shapes as in the module doc, N rows):
    what ``ReplayBuffer.add`` stores and ``sample`` returns. ``done`` and ``mask`` are float
    0/1; ``horizon`` None means 1 (one-step rows); ``frame`` and ``next_frame`` are None
    without an ego frame."""

    inputs: Tensor
    actions: Tensor
    rewards: Tensor
    next_inputs: Tensor
    done: Tensor
    mask: Tensor
    horizon: Tensor | None = None
    frame: Tensor | None = None
    next_frame: Tensor | None = None


FIELDS = tuple(f.name for f in fields(Batch))


class ReplayBuffer:
    """Ring buffer of ``capacity`` transitions on ``device``; the newest ``capacity`` stay.
    ``in_dim`` is F, ``frame_dim`` fd (0: no frames stored)."""

    def __init__(self, capacity: int, n_def: int, in_dim: int, frame_dim: int = 0,
                 act_dim: int = 5, device: torch.device | str | None = None,
                 dtype: torch.dtype = torch.float32) -> None:
        if capacity < 1:
            raise ValueError("capacity must be at least 1")
        self.capacity, self.n_def, self.in_dim = capacity, n_def, in_dim
        self.frame_dim, self.act_dim = frame_dim, act_dim
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.fields = FIELDS if frame_dim else FIELDS[:-2]
        shapes = self._shapes()
        for name in self.fields:
            setattr(self, name, torch.zeros((capacity,) + shapes[name], device=self.device,
                                            dtype=dtype))
        self.ptr = 0  # next row to write
        self.size = 0  # rows filled
        self.added = 0  # transitions ever added (for logging)

    def _shapes(self) -> dict[str, tuple[int, ...]]:
        n, F, fd = self.n_def, self.in_dim, self.frame_dim
        return {"inputs": (n, F), "actions": (n, self.act_dim), "rewards": (n,),
                "next_inputs": (n, F), "done": (n,), "mask": (n,), "horizon": (),
                "frame": (n, fd), "next_frame": (n, fd)}

    def __len__(self) -> int:
        return self.size

    def add(self, rows: Batch) -> None:
        """Append T transitions (leading axis T, shapes as in the module doc; the frames
        given exactly when the buffer stores them), wrapping around; if T > capacity only
        the last ``capacity`` are kept."""
        T = rows.inputs.shape[0]
        if (rows.frame is not None) != bool(self.frame_dim) or (
                rows.frame is None) != (rows.next_frame is None):
            raise ValueError("frame and next_frame go with a buffer made with a frame_dim, and only there")
        data = {k: getattr(rows, k) for k in self.fields}
        if data["horizon"] is None:
            data["horizon"] = torch.ones(T, device=rows.inputs.device)
        shapes = self._shapes()
        for name, x in data.items():
            if tuple(x.shape) != (T,) + shapes[name]:
                raise ValueError(f"{name} must be {(T,) + shapes[name]}, got {tuple(x.shape)}")
        self.added += T
        if T == 0:
            return
        if T > self.capacity:
            data = {k: v[T - self.capacity:] for k, v in data.items()}
            self.ptr = (self.ptr + T - self.capacity) % self.capacity
            T = self.capacity
        idx = (self.ptr + torch.arange(T, device=self.device)) % self.capacity
        for name, x in data.items():
            buf = getattr(self, name)
            buf[idx] = x.to(device=self.device, dtype=buf.dtype)
        self.ptr = (self.ptr + T) % self.capacity
        self.size = min(self.size + T, self.capacity)

    def sample(self, batch_size: int, gen: torch.Generator) -> Batch:
        """``batch_size`` rows uniformly with replacement (drawn on ``gen``'s device)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = torch.randint(0, self.size, (batch_size,), generator=gen, device=gen.device)
        idx = idx.to(self.device)
        return Batch(**{name: getattr(self, name).index_select(0, idx) for name in self.fields})

    def state_dict(self) -> dict[str, Any]:
        """The filled rows (in storage order) and the ring position, for checkpoints."""
        state: dict[str, Any] = {name: getattr(self, name)[:self.size].clone()
                                 for name in self.fields}
        state.update(capacity=self.capacity, ptr=self.ptr, size=self.size, added=self.added)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore from ``state_dict()``; capacity and shapes must match this buffer."""
        if state["capacity"] != self.capacity:
            raise ValueError(f"checkpoint buffer capacity {state['capacity']} != {self.capacity}")
        size, shapes = int(state["size"]), self._shapes()
        for name in self.fields:
            if name not in state:
                raise ValueError(f"checkpoint buffer has no {name} (a run from before stored "
                                 f"network inputs, or with other net settings)")
            x = state[name]
            if tuple(x.shape) != (size,) + shapes[name]:
                raise ValueError(f"checkpoint buffer {name} has shape {tuple(x.shape)}, "
                                 f"expected {(size,) + shapes[name]}")
            buf = getattr(self, name)
            buf.zero_()
            buf[:size] = x.to(device=self.device, dtype=buf.dtype)
        self.ptr, self.size, self.added = int(state["ptr"]), size, int(state["added"])
