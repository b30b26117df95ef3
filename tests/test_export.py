"""mrpm export: committed runs' best teams as TorchScript and ONNX files that give the runs'
actions on states of an evaluate-style rollout, with their inputs and outputs documented."""

import json
from pathlib import Path

import pytest
import torch

from mrpm_cli.cli.app import main
from mrpm_cli.export import CHECK_STATES, onnx_tolerance, recorded_states
from mrpm_cli.runs.training import best_team_policy

RESULTS = Path(__file__).resolve().parents[1] / "results"
RUNS = {"2v3": RESULTS / "compare-55min/runs/2v3-mrpm-full-s0",
        "3v5": RESULTS / "compare-55min/runs/3v5-mrpm-full-s0",
        "entity": RESULTS / "scaling-2v3-entity/runs/2v3-mrpm-full-s0",
        "mappo": RESULTS / "compare-55min/runs/2v3-mappo-full-s0"}


def _export(run, fmt, out, capsys):
    code = main(["export", str(run), "--format", fmt, "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert captured.err == ""
    return json.loads(captured.out)


def _states_and_actions(run):
    """1,000 states of an evaluate-style rollout of the run, and the run's actions on them."""
    cfg, policy = best_team_policy(run, torch.device("cpu"))
    obs = recorded_states(cfg, policy)
    assert obs.shape == (CHECK_STATES, cfg.scene.n_def, cfg.scene.obs_dim)
    return cfg, obs, policy(None, obs)


@pytest.mark.parametrize("name", ["2v3", "3v5", "entity", "mappo"])
def test_torchscript_gives_the_runs_actions_exactly(name, tmp_path, capsys):
    out = tmp_path / "team.pt"
    summary = _export(RUNS[name], "torchscript", out, capsys)
    cfg, obs, expected = _states_and_actions(RUNS[name])
    _, policy = best_team_policy(RUNS[name], torch.device("cpu"))
    extra = {"mrpm.json": ""}
    team = torch.jit.load(str(out), _extra_files=extra)
    with torch.no_grad():
        assert torch.equal(team(obs), expected)
        assert torch.equal(team(obs[:1]), policy(None, obs[:1]))  # any batch size, one too
    meta = json.loads(extra["mrpm.json"])
    assert meta["inputs"]["obs"]["shape"] == ["batch", cfg.scene.n_def, cfg.scene.obs_dim]
    assert meta["outputs"]["actions"]["shape"] == ["batch", cfg.scene.n_def, 5]
    assert "b_c = 200.0 m" in meta["inputs"]["obs"]["units"]
    assert "world frame" in meta["inputs"]["obs"]["frame"] and meta["encoder"] == cfg.net.encoder
    assert summary["check"] == {"states": CHECK_STATES, "max_abs_diff": 0.0, "tolerance": 0.0}
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file


@pytest.mark.parametrize("name", ["2v3", pytest.param("3v5", marks=pytest.mark.slow)])
def test_onnx_gives_the_runs_actions_within_tolerance(name, tmp_path, capsys):
    onnx = pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    out = tmp_path / "team.onnx"
    summary = _export(RUNS[name], "onnx", out, capsys)
    cfg, obs, expected = _states_and_actions(RUNS[name])
    assert onnx_tolerance(cfg) == pytest.approx(1e-5 if name == "2v3" else 3e-4)  # 3v5: gain 30
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])  # optimised
    got = torch.from_numpy(session.run(["actions"], {"obs": obs.numpy()})[0])
    assert (got - expected).abs().max() <= onnx_tolerance(cfg)
    assert summary["check"]["max_abs_diff"] <= onnx_tolerance(cfg)
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert json.loads(meta["mrpm"])["case"] == name


def test_bad_export_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys):
    no_best = tmp_path / "run"
    no_best.mkdir()
    for name in ("config.yaml", "meta.yaml"):
        (no_best / name).write_text((RUNS["2v3"] / name).read_text())
    out = tmp_path / "team.pt"
    cases = [([str(no_best)], "has no best_team.pt"),
             ([str(tmp_path / "missing")], "does not exist"),
             ([str(RUNS["2v3"]), "--format", "tflite"], "unknown format 'tflite'"),
             ([str(RUNS["2v3"]), "--out", str(tmp_path)], "is a folder")]
    for argv, message in cases:
        if "--out" not in argv:
            argv = argv + ["--out", str(out)]
        assert main(["export", *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith("mrpm: error: ") and err.count("\n") == 1 and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_onnx_without_its_extra_is_one_line(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # as if not installed
    out = tmp_path / "team.onnx"
    assert main(["export", str(RUNS["2v3"]), "--format", "onnx", "--out", str(out)]) == 2
    assert capsys.readouterr().err == ("mrpm: error: --format onnx needs onnx, onnxscript and "
                                       "onnxruntime: pip install 'mrpm[onnx]'\n")
    assert not out.exists()


def _through_onnxruntime(fn, *args, mrpm_kernels=True):
    """``fn`` on float32 tensors, exported (with mrpm's translations) and run by onnxruntime."""
    ort = pytest.importorskip("onnxruntime")
    from mrpm_cli.onnx_kernels import TRANSLATIONS

    class Module(torch.nn.Module):
        def forward(self, *xs):
            return fn(*xs)

    program = torch.onnx.export(Module().eval(), args, dynamo=True, optimize=False, verbose=False,
                                custom_translation_table=TRANSLATIONS if mrpm_kernels else None)
    session = ort.InferenceSession(program.model_proto.SerializeToString(),
                                   providers=["CPUExecutionProvider"])
    names = [i.name for i in session.get_inputs()]
    return torch.from_numpy(session.run(None, dict(zip(names, (a.numpy() for a in args))))[0])


def test_onnx_sigmoid_and_hypot_round_as_torch_does():
    """2^16 values (a multiple of torch's vector width: no value in its scalar tail): the
    exported sigmoid and hypot give torch's float32 results bit for bit, where
    onnxruntime's own Sigmoid does not."""
    pytest.importorskip("onnxscript")
    g = torch.Generator().manual_seed(0)
    edges = torch.tensor([0.0, -0.0, 1e-30, -1e-30, 50.0, -50.0, 90.0, -90.0, 104.5, -104.5,
                          200.0, -200.0, float("inf"), -float("inf")])
    x = torch.cat([edges, (torch.rand(2 ** 16 - len(edges), generator=g) - 0.5) * 40])
    assert torch.equal(_through_onnxruntime(torch.sigmoid, x), torch.sigmoid(x))
    assert not torch.equal(_through_onnxruntime(torch.sigmoid, x, mrpm_kernels=False),
                           torch.sigmoid(x))
    a, b = torch.randn(2, 2 ** 16, generator=g) * 10
    a[:4] = torch.tensor([0.0, 3.0, 1e-30, 1e30])
    b[:4] = torch.tensor([0.0, 4.0, 1e-30, 1e30])
    assert torch.equal(_through_onnxruntime(torch.hypot, a, b), torch.hypot(a, b))


def test_a_failed_write_of_the_exported_team_is_one_line_exit_1(tmp_path, capsys, full_disk):
    full_disk("team.pt")
    out = tmp_path / "team.pt"
    assert main(["export", str(RUNS["2v3"]), "--out", str(out)]) == 1
    assert capsys.readouterr().err == (f"mrpm: error: cannot write the exported team {out}: "
                                       f"No space left on device (ENOSPC)\n")
    assert list(tmp_path.iterdir()) == []
