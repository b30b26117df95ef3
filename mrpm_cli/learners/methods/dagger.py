"""DAgger for plan-level actors (``--method dagger`` with ``net.action=plan``; not in the
paper; the actions: ``policies/plan.py``).

A generation plays ``dagger.episodes`` fresh training episodes in one scene batch: a share
beta = ``dagger.beta * dagger.beta_decay ** generation`` of them (drawn per episode) flown
by the case's ``assign``, the rest by the student, the plan-level team (greedy: the argmax
choice, flown by ``Assign.fly``). At every ``dagger.label_every``-th step the teacher
(``dagger.teacher``: ``lookahead``, which plays ``assign`` variants forward in the scene,
or ``assign``) labels the states of every running episode with its decision per defender
(target and mode, ``PlanCommands.classes``); the network inputs and labels join a dataset
of the newest ``dagger.dataset`` labelled states. Then ``dagger.updates`` minibatch steps
of cross-entropy (Adam) on the whole dataset, the logits of intruders that do not run
masked out as in play. x* candidates: the student team. The dataset, the optimiser and
the actors are in the checkpoint, so a resumed run equals one played in one go.

The teacher and ``assign`` act only in training episodes; tests and ``mrpm evaluate``
play the student alone, with ``Assign.fly`` as its fixed controller.
"""

from __future__ import annotations

import copy
import math

import torch
from torch import Tensor
from torch.nn import functional as F

from ...config import Config
from ...evaluation import scripted_policy
from ...policies.defenders import recall
from ...policies.features import ObservationFeatures
from ...policies.lookahead import Lookahead
from ...policies.networks import TeamActors
from ...policies.plan import PlanCommands
from ...scene.mrpe import select_episodes
from ..protocol import Act, Played, episode_columns, episode_metrics


class DAggerLearner:
    """The plan-level student, its dataset of teacher labels and its optimiser."""

    columns = episode_columns("dagger", "the generation's training episodes") | {
        "beta": "share of the generation's episodes drawn to be flown by assign",
        "labels": "states labelled this generation",
        "dataset": "labelled states held after this generation",
        "label_accuracy": "share of this generation's labelled decisions (live defenders) "
                          "that the student chose, before its updates",
        "teacher_wins": "share of this generation's labelled states from which lookahead's "
                        "chosen variant won in simulation (NaN with dagger.teacher assign)",
        "loss": "mean cross-entropy over the generation's minibatch steps (NaN without any)",
    }
    records = False

    def __init__(self, cfg: Config, device: torch.device, features: ObservationFeatures,
                 generator: torch.Generator):
        self.cfg, self.d, self.device = cfg, cfg.dagger, device
        self.features, self.generator = features, generator
        self.fresh_episodes = self.d.episodes
        self.plan = PlanCommands.from_config(cfg, features)
        self.actor = TeamActors.from_config(1, cfg.scene, cfg.net, device, generator, features,
                                            plan=self.plan)
        self.opt = torch.optim.Adam(self.actor.parameters(), lr=self.d.lr)
        self.assign = scripted_policy("assign", cfg)  # flies the beta share of the episodes
        self.teacher = scripted_policy(self.d.teacher, cfg)
        n_def = cfg.scene.n_def
        self.x = torch.zeros(self.d.dataset, n_def, features.out_dim, device=device)
        # labels: a class per defender, -1 for dead defenders
        self.y = torch.full((self.d.dataset, n_def), -1, dtype=torch.long, device=device)
        self.count = 0  # labelled states ever added (the dataset is a ring of the newest)
        self.generation = 0
        self._flown: tuple[Tensor, Tensor] | None = None  # (seeds, flown by assign) this generation
        # this generation's labels: (inputs, classes, whether the teacher's variant won)
        self._new: list[tuple[Tensor, Tensor, Tensor | None]] = []

    def beta(self) -> float:
        return self.d.beta * self.d.beta_decay ** self.generation

    def episode_seeds(self, fresh: Tensor) -> Tensor:
        return fresh

    def policy(self) -> Act:
        """The student on every episode but the beta share (drawn here), which ``assign``
        flies; the teacher labels every ``label_every``-th step."""
        b = self.fresh_episodes
        flown = (torch.rand(b, generator=self.generator) < self.beta()).to(self.device)
        self._flown, self._new = None, []

        def act(x: Tensor, frame: Tensor | None, state, obs: Tensor) -> Tensor:
            if self._flown is None:
                self._flown = (state.seeds, flown)
            actions = self.plan(state, obs, x, self.actor.logits(x[None])[0])
            teach = recall(*self._flown, state.seeds, False)
            if bool(teach.any()):
                rows = teach.nonzero()[:, 0]
                actions[rows] = self.assign(select_episodes(state, rows), None)
            if state.step % self.d.label_every == 0:
                self._label(state, obs, x)
            return actions

        return act

    def _label(self, state, obs: Tensor, x: Tensor) -> None:
        """The teacher's decisions at the running episodes of this step, as class indices
        (-1 for dead defenders and where no intruder runs), kept for ``learn``."""
        rows = (~state.ended).nonzero()[:, 0]
        if rows.shape[0] == 0:
            return
        part = state if rows.shape[0] == state.seeds.shape[0] else select_episodes(state, rows)
        o, xr = obs[rows], x[rows]
        wins = variant = None
        if isinstance(self.teacher, Lookahead):
            label = self.teacher.label(part)
            decision, wins, variant = label.decision, label.wins, label.variant
        else:
            decision = self.teacher.decide(part)
        y = self.plan.classes(decision.target, decision.hold_radius, o, variant)
        alive = part.running[:, :self.features.n_def]
        self._new.append((xr, torch.where(alive, y, torch.full_like(y, -1)), wins))

    def learn(self, played: Played) -> tuple[dict[str, float | Tensor], int]:
        metrics = episode_metrics(played.results, slice(None), "dagger")
        metrics["beta"] = self.beta()
        x = torch.cat([n[0] for n in self._new])
        y = torch.cat([n[1] for n in self._new])
        won = [n[2] for n in self._new if n[2] is not None]
        metrics["teacher_wins"] = float(torch.cat(won).float().mean()) if won else math.nan
        with torch.no_grad():
            logits = self.plan.masked(self.actor.logits(x[None])[0], x)
            valid = _labelled(logits, y)
            hit = (logits.argmax(-1) == y)[valid]
        metrics["label_accuracy"] = float(hit.float().mean()) if bool(valid.any()) else math.nan
        self._store(x, y)
        losses = [self._update() for _ in range(self.d.updates if self.count else 0)]
        losses = [v for v in losses if v is not None]
        metrics.update(labels=x.shape[0], dataset=min(self.count, self.d.dataset),
                       loss=sum(losses) / len(losses) if losses else math.nan)
        self.generation += 1
        self._new = []
        return metrics, len(losses)

    def _store(self, x: Tensor, y: Tensor) -> None:
        """Append labelled states to the ring of the newest ``dagger.dataset``."""
        size = self.d.dataset
        x, y = x[-size:], y[-size:]
        at = (self.count + torch.arange(x.shape[0], device=self.device)) % size
        self.x[at], self.y[at] = x, y
        self.count += x.shape[0]

    def _update(self) -> float | None:
        """One cross-entropy minibatch step; None if the minibatch holds no label."""
        held = min(self.count, self.d.dataset)
        idx = torch.randint(held, (self.d.batch_size,), generator=self.generator).to(self.device)
        xb, yb = self.x[idx], self.y[idx]
        logits = self.plan.masked(self.actor.logits(xb[None])[0], xb)  # (b, n_def, C)
        valid = _labelled(logits, yb)
        if not bool(valid.any()):
            return None
        loss = F.cross_entropy(logits[valid], yb[valid])
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        return float(loss.detach())

    def candidates(self) -> Tensor:
        return self.actor.flat()

    def state_dict(self) -> dict:
        held = min(self.count, self.d.dataset)
        # copies: the live tensors change in place at the next update
        return {"dagger_actor": copy.deepcopy(self.actor.state_dict()),
                "dagger_opt": copy.deepcopy(self.opt.state_dict()),
                "dagger_x": self.x[:held].clone(), "dagger_y": self.y[:held].clone(),
                "dagger_count": self.count, "dagger_generation": self.generation}

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["dagger_actor"])
        self.opt.load_state_dict(state["dagger_opt"])
        held = state["dagger_x"].shape[0]
        self.x[:held], self.y[:held] = state["dagger_x"], state["dagger_y"]
        self.count, self.generation = int(state["dagger_count"]), int(state["dagger_generation"])


def _labelled(masked_logits: Tensor, y: Tensor) -> Tensor:
    """Where a label counts: a live defender's (y >= 0) whose class the mask leaves open."""
    open_ = masked_logits.gather(-1, y.clamp(min=0)[..., None])[..., 0].isfinite()
    return (y >= 0) & open_
