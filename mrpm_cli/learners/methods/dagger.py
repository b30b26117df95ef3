"""DAgger for plan-level actors (``--method dagger`` with ``net.action=plan``; not in the
paper; the actions: ``policies/plan.py``).

A generation plays ``dagger.episodes`` fresh training episodes in one scene batch: a share
beta = ``dagger.beta * dagger.beta_decay ** generation`` of them (drawn per episode) flown
by the case's ``assign``, the rest by the student, the plan-level team (greedy: the argmax
choice, flown by ``Assign.fly``). At every ``dagger.label_every``-th step the teacher
(``dagger.teacher``: ``lookahead``, which plays ``assign`` variants forward in the scene,
or ``assign``) labels the states of every running episode with its decision per defender
(target and mode, ``PlanCommands.classes``); the network inputs and labels join a dataset
of the newest ``dagger.dataset`` labelled states. With ``dagger.student_first`` the
student is first played forward in simulation from each state to be labelled (greedy,
deciding every step, on the simulation seeds lookahead uses); where it wins, its own choice
is the label, and the teacher labels only the states it loses from: the labels improve on
the student and on the teacher both, and the teacher's cost falls as the student learns. Then ``dagger.updates`` minibatch steps
of cross-entropy (Adam) on the whole dataset, the logits of intruders that do not run
masked out as in play. x* candidates: the student team. The dataset, the optimiser and
the actors are in the checkpoint, so a resumed run equals one played in one go.

The teacher and ``assign`` act only in training episodes; tests and ``mrpm evaluate``
play the student alone, with ``Assign.fly`` as its fixed controller.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import torch
from torch import Tensor
from torch.nn import functional as F

from ...config import Config, RewardConfig
from ...evaluation import scripted_policy
from ...policies.defenders import recall
from ...policies.features import ObservationFeatures
from ...policies.lookahead import Lookahead, simulation_seeds
from ...policies.networks import TeamActors
from ...policies.plan import PlanCommands
from ...scene.mrpe import MRPE, select_episodes
from ...scene.rollout import play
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
        "student_wins": "share of this generation's labelled states from which the student "
                        "won in simulation (its own choice their label; NaN without "
                        "dagger.student_first)",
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
        self.env = MRPE(cfg.scene, device)  # the student's simulations (student_first)
        n_def = cfg.scene.n_def
        self.x = torch.zeros(self.d.dataset, n_def, features.out_dim, device=device)
        # labels: a class per defender, or with dagger.labels winners one per variant and
        # defender, -1 in the rows of variants that do not win (and for dead defenders)
        self.n_variants = len(self.teacher.settings) if self.d.labels == "winners" else 0
        shape = (self.d.dataset, self.n_variants, n_def) if self.n_variants else (self.d.dataset, n_def)
        self.y = torch.full(shape, -1, dtype=torch.long, device=device)
        self.count = 0  # labelled states ever added (the dataset is a ring of the newest)
        self.generation = 0
        self._flown: tuple[Tensor, Tensor] | None = None  # (seeds, flown by assign) this generation
        # this generation's labels: (inputs, classes, teacher won, student won)
        self._new: list[tuple[Tensor, Tensor, Tensor | None, Tensor | None]] = []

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
        """The labels at the running episodes of this step, as class indices (-1 for dead
        defenders and where no intruder runs), kept for ``learn``: the teacher's decisions,
        or with ``student_first`` the student's own where it wins from here."""
        rows = (~state.ended).nonzero()[:, 0]
        if rows.shape[0] == 0:
            return
        part = state if rows.shape[0] == state.seeds.shape[0] else select_episodes(state, rows)
        o, xr = obs[rows], x[rows]
        y = torch.full((rows.shape[0],) + self.y.shape[1:], -1, dtype=torch.long,
                       device=x.device)
        mine = torch.zeros(rows.shape[0], dtype=torch.bool, device=x.device)
        student_won = None
        if self.d.student_first:
            mine = student_won = self._student_wins(part, o)
            with torch.no_grad():
                own = self.plan.masked(self.actor.logits(xr[mine][None])[0], xr[mine]).argmax(-1)
            if self.n_variants:
                y[mine, 0] = own
            else:
                y[mine] = own
        wins = None
        if bool((~mine).any()):
            taught = (~mine).nonzero()[:, 0]
            sub = part if taught.shape[0] == rows.shape[0] else select_episodes(part, taught)
            if self.n_variants:
                y[taught], wins = self._winners(sub, o[taught])
            else:
                variant = None
                if isinstance(self.teacher, Lookahead):
                    label = self.teacher.label(sub)
                    decision, wins, variant = label.decision, label.wins, label.variant
                else:
                    decision = self.teacher.decide(sub)
                y[taught] = self.plan.classes(decision.target, decision.hold_radius,
                                              o[taught], variant)
        alive = part.running[:, :self.features.n_def]
        y = torch.where(alive[:, None] if self.n_variants else alive, y, torch.full_like(y, -1))
        self._new.append((xr, y, wins, student_won))

    def _winners(self, state, obs: Tensor) -> tuple[Tensor, Tensor]:
        """Every winning variant's classes at these states (B, V, n_def), -1 in the rows of
        the variants that lose (where none wins: the first variant's), and whether any wins."""
        won, target, hold = self.teacher.winners(state)
        rows = torch.arange(state.seeds.shape[0], device=obs.device)
        y = torch.stack([self.plan.classes(target[v], hold[v], obs, torch.full_like(rows, v))
                         for v in range(won.shape[0])], 1)
        keep = won.T.clone()
        keep[:, 0] |= ~won.any(0)
        return torch.where(keep[..., None], y, torch.full_like(y, -1)), won.any(0)

    def _student_wins(self, state, obs: Tensor) -> Tensor:
        """Whether the student, played greedily from these states to the end in simulation
        (lookahead's simulation seeds, a choice every step), wins each episode (B,)."""
        def student(s, o):
            x = self.features(o)
            return self.plan.fly(s, *self.plan.choose(self.actor.logits(x[None])[0], x, o))

        sim = replace(state, seeds=simulation_seeds(state.seeds))
        return play(self.env, student, None, RewardConfig(), compact=True,
                    start=(sim, obs)).success

    def learn(self, played: Played) -> tuple[dict[str, float | Tensor], int]:
        metrics = episode_metrics(played.results, slice(None), "dagger")
        metrics["beta"] = self.beta()
        x = torch.cat([n[0] for n in self._new])
        y = torch.cat([n[1] for n in self._new])
        for name, i in (("teacher_wins", 2), ("student_wins", 3)):
            won = [n[i] for n in self._new if n[i] is not None]
            metrics[name] = float(torch.cat(won).float().mean()) if won else math.nan
        with torch.no_grad():
            logits = self.plan.masked(self.actor.logits(x[None])[0], x)
            chosen = logits.argmax(-1)
            if self.n_variants:  # the share of states whose choice is a winner's, whole
                match = ((chosen[:, None] == y) | (y < 0)).all(-1) & (y >= 0).any(-1)
                valid = (y >= 0).any(-1).any(-1)
                hit = match.any(-1)[valid]
            else:
                valid = _labelled(logits, y)
                hit = (chosen == y)[valid]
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
        if self.n_variants:
            loss = _any_winner_loss(logits, yb)
            if loss is None:
                return None
        else:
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



def _any_winner_loss(masked_logits: Tensor, y: Tensor) -> Tensor | None:
    """-log of the probability that the team's choice is one of the winning variants'
    (y (b, V, n_def), -1: not a winner / dead defender): per state the log-sum-exp over
    its winners of the defenders' summed log-probabilities, meaned over the states that
    have a winner; None if none has."""
    logp = F.log_softmax(masked_logits, -1)  # (b, n_def, C)
    lp = logp[:, None].expand(-1, y.shape[1], -1, -1).gather(-1, y.clamp(min=0)[..., None])[..., 0]
    joint = torch.where(y >= 0, lp, torch.zeros_like(lp)).sum(-1)  # (b, V)
    ok = (y >= 0).any(-1) & joint.isfinite()
    has = ok.any(-1)
    if not bool(has.any()):
        return None
    return -torch.logsumexp(joint.masked_fill(~ok, -torch.inf), -1)[has].mean()


def _labelled(masked_logits: Tensor, y: Tensor) -> Tensor:
    """Where a label counts: a live defender's (y >= 0) whose class the mask leaves open."""
    open_ = masked_logits.gather(-1, y.clamp(min=0)[..., None])[..., 0].isfinite()
    return (y >= 0) & open_
