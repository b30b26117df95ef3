"""``mrpm export``: a trained run's best team (x*) as one file that flies from the
observation alone, outside mrpm: TorchScript (``torch.jit.load``) or ONNX (onnxruntime).

The file holds the whole actor: the fixed input transform (``policies/features.py``: sorted
intruders, polar and intercept inputs, the ego frame, entity tokens, whatever the run
trained with) and the actors (MLP or entity encoder), and maps SPEC §1's observations
``obs`` (B, n_def, 10 (n_def + n_int)) to the scene's world-frame actions ``actions``
(B, n_def, 5) (the ego-frame command turned back, velocity commands flown as the
acceleration that tracks them). Its metadata (TorchScript: the extra file ``mrpm.json``;
ONNX: the metadata entry ``mrpm``) says what the inputs and outputs are: shapes, units,
frame, the scene constants they are scaled by, and the run it came from.

Before the file is renamed into place (``paths.atomic_write``), the exported team plays
states recorded from an evaluate-style rollout of the run (its x*, noise-free, on
evaluation episodes) against the run's own policy: TorchScript must give the same actions
bit for bit, onnxruntime within ``onnx_tolerance`` (1e-5; with velocity commands times their
gain), the sigmoid, whose kernel rounds otherwise in onnxruntime, written as torch computes
it (``onnx_kernels.py``).
"""

from __future__ import annotations

import json
import warnings
from contextlib import contextmanager
from pathlib import Path

import torch
from torch import nn

from . import rng
from .config import Config, ConfigError
from .errors import echo
from .paths import atomic_write, check_path

FORMATS = ("torchscript", "onnx")
META_KEY = "mrpm"  # ONNX metadata key; TorchScript: the extra file mrpm.json
# onnxruntime's float32 kernels round otherwise than torch's (torch's sqrt on MKL builds is
# 1 ulp off in a fifth of values, onnxruntime's is correctly rounded; the policies keep
# torch's so that committed runs replay bit for bit): the actors' own outputs agree within
# 1e-5; with net.velocity_commands the velocity control multiplies the difference by its
# gain v_max,def / (dt a_max,def) (30 in the 3v5 preset), so the tolerance is 1e-5 times it
ONNX_TOLERANCE = 1e-5
CHECK_STATES = 1000


class ExportedTeam(nn.Module):
    """One team of actors with its input transform: obs (B, n_def, obs_dim) -> world-frame
    actions (B, n_def, 5) in [0, 1]."""

    def __init__(self, actors):
        super().__init__()
        self.actors = actors

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x, frame = self.actors.inputs(obs[None])
        return self.actors.act(x, frame)[0]


class CheckFailed(RuntimeError):
    """The exported file does not reproduce the run's actions."""


def check_target(out: Path, fmt: str) -> Path:
    """``--out`` checked before any work: a file path (not a folder), and the format's
    extra installed."""
    if fmt not in FORMATS:
        raise ConfigError(f"unknown format {echo(repr(fmt))} (known: {', '.join(FORMATS)})")
    out = check_path(out, "--out")
    if out.is_dir():
        raise ConfigError(f"--out {echo(out)} is a folder: give a file name, such as "
                          f"{echo(out / ('team.onnx' if fmt == 'onnx' else 'team.pt'))}")
    if fmt == "onnx":
        try:
            import onnx  # noqa: F401
            import onnxruntime  # noqa: F401
            import onnxscript  # noqa: F401
        except ImportError:
            raise ConfigError("--format onnx needs onnx, onnxscript and onnxruntime: "
                              "pip install 'mrpm[onnx]'") from None
    return out


def recorded_states(cfg: Config, policy, count: int = CHECK_STATES, episodes: int = 16,
                    device: torch.device | str = "cpu") -> torch.Tensor:
    """``count`` observations (count, n_def, obs_dim) met by ``policy`` in an evaluate-style
    rollout (evaluation seed ``cfg.eval.seed``, the scene in float32): every live step of
    ``episodes`` episodes, evenly thinned to ``count`` (fewer if the episodes have fewer)."""
    from .scene import MRPE
    from .scene.rollout import play

    seen: list[torch.Tensor] = []

    def recording(state, obs):
        seen.append(obs[~state.ended])
        return policy(state, obs)

    env = MRPE(cfg.scene, device)
    play(env, recording, rng.eval_seeds(cfg.eval.seed, 0, episodes, device), cfg.reward)
    states = torch.cat(seen)
    pick = torch.linspace(0, len(states) - 1, min(count, len(states))).round().long()
    return states[pick].contiguous()


def metadata(cfg: Config, run: str, generation: int | None) -> dict:
    """What the exported file's inputs and outputs are (shapes, units, frame)."""
    s, n = cfg.scene, cfg.net
    agents = s.n_def + s.n_int
    return {
        "what": "mrpm defender team (x*, the run's best team by test fitness), noise-free",
        "run": run, "case": s.case, "method": cfg.train.method, "reward": cfg.reward.variant,
        "train_seed": cfg.train.seed, "generation_of_best": generation,
        "encoder": n.encoder,
        "input_transform": {k: getattr(n, k) for k in (
            "rel_pos_scale", "sort_intruders", "polar_inputs", "ego_frame",
            "velocity_commands", "intercept_inputs")},
        "inputs": {"obs": {
            "shape": ["batch", s.n_def, s.obs_dim], "dtype": "float32",
            "layout": (f"row i is defender i's observation (SPEC §1): two halves [p(t-1), "
                       f"p(t)] (at t = 0 both p(0)), each {agents} blocks of 5 values; block 0 "
                       f"the defender itself [x, y, vx, vy, Run], blocks 1..{agents - 1} every "
                       f"other agent j [x_j - x, y_j - y, vx_j - vx, vy_j - vy, Run_j], the "
                       f"other defenders by index, then the {s.n_int} intruders by index; a "
                       f"done agent's block is zeros with Run 0"),
            "units": (f"positions divided by the arena side b_c = {s.arena} m, velocities by "
                      f"the defenders' top speed v_max,def = {s.def_v_max} m/s; Run 1 "
                      f"running, 0 done"),
            "frame": (f"world frame of the scene: x right, y up, origin at a corner of the "
                      f"square arena [0, {s.arena}]^2 m; the protected region is the circle "
                      f"of radius {s.region_radius} m about {list(s.center)} m"),
            "rate": f"one observation per defender per step of dt = {s.dt} s"}},
        "outputs": {"actions": {
            "shape": ["batch", s.n_def, 5], "dtype": "float32", "range": [0.0, 1.0],
            "meaning": (f"per defender (up, down, left, right, stop) in the world frame: "
                        f"the acceleration a = {s.def_a_max} m/s^2 * (right - left, up - "
                        f"down), clipped to norm a_max,def = {s.def_a_max} m/s^2, held for "
                        f"one step; the speed is limited to v_max,def = {s.def_v_max} m/s; "
                        f"stop has no effect")}},
        "scene": {"arena_m": s.arena, "center_m": list(s.center), "region_radius_m":
                  s.region_radius, "dt_s": s.dt, "def_v_max_m_s": s.def_v_max,
                  "def_a_max_m_s2": s.def_a_max, "n_def": s.n_def, "n_int": s.n_int},
    }


def _trace(module: nn.Module, example: torch.Tensor):
    """``torch.jit.trace`` on a few states. Its warnings about shapes read as numbers are
    about team sizes, fixed for a team; that no branch on the data was fixed with them is
    what the check on all the recorded states shows."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return torch.jit.trace(module, (example[:8],), check_trace=False)


def export_team(run_dir: Path, fmt: str, out: Path, case: str | None = None,
                states: int = CHECK_STATES) -> dict:
    """Write ``run_dir``'s x* to ``out`` as ``fmt`` (after the check of the module
    docstring); returns a summary with the check's numbers."""
    from .runs.folder import shown_path
    from .runs.training import BEST, best_team_actors

    out = check_target(out, fmt)
    device = torch.device("cpu")
    cfg, actors = best_team_actors(run_dir, device, case=case)
    if actors.plan is not None:
        raise ConfigError(f"{echo(run_dir)} is a plan-level team (net.action plan): its "
                          f"actions need assign's controller and the scene state, which an "
                          f"export of the actors does not hold")
    module = ExportedTeam(actors).eval()
    for p in module.parameters():
        p.requires_grad_(False)
    policy = lambda state, obs: module(obs)  # noqa: E731
    from .policies.networks import team_policy

    run_policy = team_policy(actors, 0)  # what `mrpm evaluate RUN` plays
    obs = recorded_states(cfg, run_policy, states, device=device)
    with torch.no_grad():
        expected = run_policy(None, obs)
        if not torch.equal(policy(None, obs), expected):
            raise CheckFailed("the export module does not reproduce the run's actions")
    best = torch.load(run_dir / BEST, map_location="cpu", weights_only=False)
    meta = metadata(cfg, shown_path(run_dir), best.get("generation"))
    text = json.dumps(meta, indent=1)
    traced = _trace(module, obs)
    with atomic_write(out, "the exported team") as tmp:
        if fmt == "torchscript":
            with open(tmp, "wb") as f:  # a failing write keeps its OS reason
                torch.jit.save(traced, f, _extra_files={f"{META_KEY}.json": text})
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # torch.jit's deprecation note
                loaded = torch.jit.load(str(tmp))
            with torch.no_grad():
                got = loaded(obs)
            diff = float((got - expected).abs().max())
            if not torch.equal(got, expected):
                raise CheckFailed(f"the TorchScript file's actions differ from the run's by "
                                  f"up to {diff:.3g}")
        else:
            diff = _write_onnx(module, obs, tmp, text, expected, onnx_tolerance(cfg))
    return {"run": shown_path(run_dir), "format": fmt, "out": shown_path(out),
            "case": cfg.scene.case, "encoder": cfg.net.encoder,
            "inputs": {"obs": meta["inputs"]["obs"]["shape"]},
            "outputs": {"actions": meta["outputs"]["actions"]["shape"]},
            "check": {"states": int(obs.shape[0]), "max_abs_diff": diff,
                      "tolerance": 0.0 if fmt == "torchscript" else onnx_tolerance(cfg)}}


@contextmanager
def _quiet_exporter():
    """torch.onnx's exporter prints its progress on stdout and notes (torchvision is not
    installed, ...) through logging: keep stdout (--json) and stderr clean."""
    import io
    import logging
    from contextlib import redirect_stdout

    log = logging.getLogger("torch.onnx")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with redirect_stdout(io.StringIO()):
            yield
    finally:
        log.setLevel(level)


def onnx_tolerance(cfg: Config) -> float:
    """The largest difference allowed between onnxruntime's and the run's actions."""
    s = cfg.scene
    gain = s.def_v_max / (s.dt * s.def_a_max) if cfg.net.velocity_commands else 1.0
    return ONNX_TOLERANCE * max(1.0, gain)


def _write_onnx(module: nn.Module, obs: torch.Tensor, tmp: Path, text: str,
                expected: torch.Tensor, tolerance: float) -> float:
    import onnx
    import onnxruntime

    from .onnx_kernels import TRANSLATIONS

    # torch.export's exporter: the TorchScript-based one loses the input transform's writes
    # into views of its output (actions off by up to 1 on the 2v3 and 3v5 runs)
    with warnings.catch_warnings(), _quiet_exporter():
        warnings.simplefilter("ignore")
        program = torch.onnx.export(
            module, (obs,), dynamo=True, input_names=["obs"], output_names=["actions"],
            dynamic_shapes={"obs": {0: torch.export.Dim("batch", min=1)}}, verbose=False,
            optimize=False, custom_translation_table=TRANSLATIONS)
    model = program.model_proto
    model.doc_string = "mrpm defender team: see the metadata entry 'mrpm'"
    entry = model.metadata_props.add()
    entry.key, entry.value = META_KEY, text
    onnx.save(model, str(tmp))
    options = onnxruntime.SessionOptions()
    options.graph_optimization_level = onnxruntime.GraphOptimizationLevel.ORT_DISABLE_ALL
    session = onnxruntime.InferenceSession(str(tmp), options, providers=["CPUExecutionProvider"])
    got = torch.from_numpy(session.run(["actions"], {"obs": obs.numpy()})[0])
    diff = float((got - expected).abs().max())
    if not diff <= tolerance:
        raise CheckFailed(f"onnxruntime's actions differ from the run's by up to {diff:.3g} "
                          f"(more than {tolerance:g})")
    return diff
