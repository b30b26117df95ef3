"""A preallocated ring replay buffer of whole multi-agent transitions (MADDPG, Eqs. 9-10).

Row k of every array is one scene step of one episode for all n_def defenders at once, so
sampling a row samples every agent at the same index (the centralised critics need the
joint observation and action of one step):

    obs       (N, n_def, obs_dim)  o_i^t
    actions   (N, n_def, 5)        a_i^t (with the exploration noise actually played)
    rewards   (N, n_def)           r_i^t
    next_obs  (N, n_def, obs_dim)  o_i^{t+1}
    done      (N, n_def)           1 where defender i's episode *terminated* at t+1: it was
                                   damaged in this step, or every intruder is done; 0 at a
                                   time-limit cut, so the TD target still bootstraps there
    mask      (N, n_def)           1 for a defender running at t, 0 for a dead one; its
                                   actor and critic losses are masked out
    horizon   (N,)                 the steps m from obs to next_obs (1, or up to
                                   ``maddpg.n_step`` for n-step returns; ``returns.py``):
                                   the TD target bootstraps with gamma^m
    prior, next_prior (N, n_def, 5)  with ``with_prior`` only (``net.prior``): the
                                   scripted prior's actions at obs and at next_obs

Steps after an episode ended are not transitions: the caller leaves them out. Memory is
4 bytes per value: about N * n_def * (2 obs_dim + 8) * 4 bytes.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import torch

__all__ = ["Batch", "ReplayBuffer"]

Tensor = torch.Tensor
_FIELDS = ("obs", "actions", "rewards", "next_obs", "done", "mask", "horizon")
_PRIOR_FIELDS = ("prior", "next_prior")


class Batch(NamedTuple):
    """A sample of transitions, every agent at the same indices (shapes as in the module doc,
    with N = batch size); ``done`` and ``mask`` are float 0/1; ``prior`` and ``next_prior``
    None without a prior."""

    obs: Tensor
    actions: Tensor
    rewards: Tensor
    next_obs: Tensor
    done: Tensor
    mask: Tensor
    horizon: Tensor
    prior: Tensor | None = None
    next_prior: Tensor | None = None


class ReplayBuffer:
    """Ring buffer of ``capacity`` transitions on ``device``; the newest ``capacity`` stay.
    ``with_prior`` adds the fields ``prior`` and ``next_prior``."""

    def __init__(self, capacity: int, n_def: int, obs_dim: int, act_dim: int = 5,
                 device: torch.device | str | None = None,
                 dtype: torch.dtype = torch.float32, with_prior: bool = False) -> None:
        if capacity < 1:
            raise ValueError("capacity must be at least 1")
        self.capacity, self.n_def, self.obs_dim, self.act_dim = capacity, n_def, obs_dim, act_dim
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.fields = _FIELDS + (_PRIOR_FIELDS if with_prior else ())
        shapes = self._shapes()
        for name in self.fields:
            setattr(self, name, torch.zeros((capacity,) + shapes[name], device=self.device,
                                            dtype=dtype))
        self.ptr = 0  # next row to write
        self.size = 0  # rows filled
        self.added = 0  # transitions ever added (for logging)

    def _shapes(self) -> dict[str, tuple[int, ...]]:
        n = self.n_def
        return {"obs": (n, self.obs_dim), "actions": (n, self.act_dim), "rewards": (n,),
                "next_obs": (n, self.obs_dim), "done": (n,), "mask": (n,), "horizon": (),
                "prior": (n, self.act_dim), "next_prior": (n, self.act_dim)}

    def __len__(self) -> int:
        return self.size

    def add(self, obs: Tensor, actions: Tensor, rewards: Tensor, next_obs: Tensor,
            done: Tensor, mask: Tensor, horizon: Tensor | None = None,
            prior: Tensor | None = None, next_prior: Tensor | None = None) -> None:
        """Append T transitions (leading axis T, shapes as in the module doc; ``horizon``
        defaults to 1; ``prior`` and ``next_prior`` given exactly when the buffer holds
        them), wrapping around; if T > capacity only the last ``capacity`` are kept."""
        if horizon is None:
            horizon = torch.ones(obs.shape[0], device=obs.device)
        if (prior is not None) != ("prior" in self.fields) or (prior is None) != (next_prior is None):
            raise ValueError("prior and next_prior go with a buffer made with_prior, and only there")
        data = {"obs": obs, "actions": actions, "rewards": rewards, "next_obs": next_obs,
                "done": done, "mask": mask, "horizon": horizon}
        if prior is not None:
            data.update(prior=prior, next_prior=next_prior)
        shapes = self._shapes()
        T = obs.shape[0]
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
        return Batch(**{name: getattr(self, name)[idx] for name in self.fields})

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
        if "horizon" not in state:  # checkpoints from before n-step returns: one-step rows
            state = {**state, "horizon": torch.ones(size)}
        for name in self.fields:
            if name not in state:
                raise ValueError(f"checkpoint buffer has no {name} (was the run made with "
                                 f"another net.prior?)")
            x = state[name]
            if tuple(x.shape) != (size,) + shapes[name]:
                raise ValueError(f"checkpoint buffer {name} has shape {tuple(x.shape)}, "
                                 f"expected {(size,) + shapes[name]}")
            buf = getattr(self, name)
            buf.zero_()
            buf[:size] = x.to(device=self.device, dtype=buf.dtype)
        self.ptr, self.size, self.added = int(state["ptr"]), size, int(state["added"])
