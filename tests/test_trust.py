"""No command may destroy a run, and no input may crash or hang the tool (issue 25).

One test per example of the issue, then property-based tests (hypothesis) that throw
random configs, ``--set`` values, cases and paths at the validation and at the command
line and check: exit code 2, one line on stderr, no traceback, nothing new on disk.
"""

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mrpm_cli import config as config_module
from mrpm_cli.cli.app import main
from mrpm_cli.config import (MAX_STEPS, MAX_TEAM, Config, ConfigError, build_config,
                             from_dict, load_config, load_preset)

LONG = "x" * 300  # longer than a file name may be (255 bytes)
FAST = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def one_clean_line(code, err):
    """Exit 2 with exactly one line on stderr and no traceback."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, (code, err[-2000:])
    assert len(lines) == 1 and lines[0].startswith("mrpm: error: "), err[-2000:]
    assert "Traceback" not in err
    return lines[0]


def tree(*roots):
    """Every path below ``roots`` with a digest of each file's bytes."""
    found = {}
    for root in roots:
        root = Path(root)
        if not root.exists():
            continue
        for p in [root, *root.rglob("*")]:
            found[str(p)] = hashlib.sha1(p.read_bytes()).hexdigest() if p.is_file() else "dir"
    return found


@pytest.fixture(autouse=True)
def runs_dir(tmp_path, monkeypatch):
    """Default run folders under the test's own tmp dir."""
    monkeypatch.setenv("MRPM_RUNS_DIR", str(tmp_path / "runs"))
    monkeypatch.chdir(tmp_path)
    return tmp_path / "runs"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A finished 4-generation smoke run (DE, the fastest learner), trained with -q, and
    what that printed on stderr."""
    run_dir = tmp_path_factory.mktemp("trained") / "RUN"
    code = main(["train", "--preset", "smoke", "--method", "de", "-g", "4", "-q",
                 "--out", str(run_dir)])
    assert code == 0
    return run_dir


@pytest.fixture
def run_copy(trained, tmp_path):
    copy = tmp_path / "RUN"
    shutil.copytree(trained, copy)
    return copy


# ------------------------------------------------------------- the examples

def test_evaluate_baseline_out_a_training_run_is_refused(run_copy, capsys):
    before = tree(run_copy)
    code, _, err = run(["evaluate", "--baseline", "greedy", "--case", "3v5", "--out",
                        str(run_copy), "-n", "8", "-q"], capsys)
    assert "holds a training run" in one_clean_line(code, err)
    assert tree(run_copy) == before
    # and the run is still a run: it can be evaluated
    code, _, err = run(["evaluate", str(run_copy), "-n", "8", "-q", "--json"], capsys)
    assert code == 0, err


@pytest.mark.parametrize("argv", [
    ["evaluate", "--baseline", "greedy", "--preset", LONG],
    ["evaluate", "--baseline", "greedy", "--preset", LONG + ".yaml"],
    ["evaluate", "--baseline", "greedy", "--out", LONG],
    ["evaluate", "--baseline", "greedy", "--out", f"new/{LONG}"],
    ["evaluate", LONG],
    ["plot", LONG],
    ["replay", LONG],
    ["train", "--preset", "smoke", "--out", f"new/{LONG}"],
    ["train", "--resume", LONG],
    ["compare", "--methods", "greedy", "--out", f"new/{LONG}"],
    ["replay", "--baseline", "greedy", "--out", f"new/{LONG}.png"],
])
def test_file_names_too_long(argv, tmp_path, capsys):
    before = tree(tmp_path)
    code, _, err = run(argv, capsys)
    assert "too long" in one_clean_line(code, err)
    assert tree(tmp_path) == before


@pytest.mark.parametrize("setting, message", [
    ("scene.horizon=.inf", "finite"),
    ("scene.horizon=1e300", "beyond"),
    ("reward.k_alpha=.nan", "finite"),
    ("reward.sv_end=.inf", "finite"),
    ("reward.sv_end=-.inf", "finite"),
    ("scene.dt=1e-300", "steps"),
    ("scene.dt=1e-5", "steps"),
])
def test_non_finite_and_overflowing_values(setting, message, tmp_path, capsys):
    before = tree(tmp_path)
    for argv in (["evaluate", "--baseline", "greedy", "-n", "8", "-q"],
                 ["train", "--preset", "smoke", "-g", "1", "-q"]):
        code, _, err = run([*argv, "--set", setting], capsys)
        assert message in one_clean_line(code, err)
    assert tree(tmp_path) == before  # no half-made run folder


def test_huge_case_fails_fast(tmp_path, capsys):
    t0 = time.perf_counter()
    code, _, err = run(["evaluate", "--baseline", "greedy", "--case", "99999999999999999999v3",
                        "-n", "8", "-q"], capsys)
    assert f"at most {MAX_TEAM}" in one_clean_line(code, err)
    assert time.perf_counter() - t0 < 30
    assert not (tmp_path / "runs").exists()


def test_plot_out_a_folder_leaves_nothing(trained, tmp_path, capsys):
    (tmp_path / "DIR").mkdir()
    before = tree(tmp_path)
    code, _, err = run(["plot", str(trained), "--out", str(tmp_path / "DIR")], capsys)
    assert "is a folder" in one_clean_line(code, err)
    assert tree(tmp_path) == before  # no hidden temporary PNG beside it


def test_figure_write_failure_removes_its_temporary_file(tmp_path):
    """The write itself fails (the target became a folder after the check): the temporary
    file is removed and so are the parent folders made for it."""
    from mrpm_cli.errors import WriteError
    from mrpm_cli.paths import atomic_write

    target = tmp_path / "a" / "b" / "fig.png"
    with pytest.raises(WriteError, match="cannot write the file .*fig.png: Is a directory"):
        with atomic_write(target) as tmp:
            tmp.write_bytes(b"png")
            target.mkdir()  # os.replace onto a folder now fails
    shutil.rmtree(target)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a", "b"]
    with pytest.raises(RuntimeError):
        with atomic_write(tmp_path / "new" / "f.txt") as tmp:
            tmp.write_text("half")
            raise RuntimeError("the writer failed")
    assert not (tmp_path / "new").exists()


def test_resume_cannot_shorten_a_run(run_copy, capsys):
    before = tree(run_copy)
    code, _, err = run(["train", "--resume", str(run_copy), "-g", "2", "-q"], capsys)
    assert "has trained 4 generations" in one_clean_line(code, err)
    assert tree(run_copy) == before
    assert yaml.safe_load((run_copy / "config.yaml").read_text())["train"]["generations"] == 4


def test_resume_may_extend_a_run(run_copy, capsys):
    code, _, err = run(["train", "--resume", str(run_copy), "-g", "5", "-q"], capsys)
    assert code == 0, err
    assert yaml.safe_load((run_copy / "config.yaml").read_text())["train"]["generations"] == 5


@pytest.mark.parametrize("argv", [
    ["compare", "--methods", "greedy", "--reward", "u,ur"],
    ["compare", "--methods", "mrpm", "--reward", "u,ur"],
    ["compare", "--methods", "greedy", "--reward", "nope"],
    ["ablate", "--rewards", "u", "--method", "mrpm,de"],
])
def test_sweep_reward_and_method_are_checked_alike(argv, tmp_path, capsys):
    code, _, err = run([*argv, "--out", str(tmp_path / "s"), "-n", "8", "-q"], capsys)
    one_clean_line(code, err)
    assert not (tmp_path / "s").exists()


def test_numbers_as_users_write_them(tmp_path, capsys):
    cfg = build_config("2v3", overrides=["scene.dt=1e-1", "reward.k_alpha=5E-1",
                                         "train.generations=1e3", "scene.center=[1e2, 1e2]"])
    assert cfg.scene.dt == 0.1 and cfg.scene.n_steps == 300 and cfg.reward.k_alpha == 0.5
    assert cfg.train.generations == 1000 and isinstance(cfg.train.generations, int)
    assert cfg.scene.center == (100.0, 100.0)
    with pytest.raises(ConfigError, match="integer"):
        build_config("2v3", overrides=["train.generations=1.5e0"])
    code, _, err = run(["evaluate", "--baseline", "static", "--set", "scene.dt=1e-1", "-n", "4",
                        "--set", "eval.batch_size=4", "-q", "--out", str(tmp_path / "e")], capsys)
    assert code == 0, err
    assert yaml.safe_load((tmp_path / "e" / "config.yaml").read_text())["scene"]["dt"] == 0.1


def test_train_quiet_prints_no_progress_lines(tmp_path, capsys):
    """Without -q and without a terminal, a progress line per test (every 2 generations
    in the smoke preset); with -q, none: stderr stays empty."""
    code, _, err = run(["train", "--preset", "smoke", "--method", "de", "-g", "2",
                        "--out", str(tmp_path / "loud")], capsys)
    assert code == 0 and "generation 2/2" in err
    code, _, err = run(["train", "--preset", "smoke", "--method", "de", "-g", "2", "-q",
                        "--out", str(tmp_path / "quiet")], capsys)
    assert code == 0 and err == ""


@pytest.mark.parametrize("argv", [
    ["evaluate", "--baseline", "greedy", "--set", "scene.n_def=" + "y" * 100_000],
    ["evaluate", "--baseline", "y" * 100_000],
    ["evaluate", "--baseline", "greedy", "--case", "y" * 100_000],
    ["evaluate", "--baseline", "greedy", "--set", "scene." + "y" * 100_000 + "=1"],
    ["evaluate", "--baseline", "greedy", "--preset", "y" * 100_000],
    ["evaluate", "--baseline", "greedy", "--episodes", "9" * 100_000],
    ["evaluate", "--baseline", "greedy", "--set", "scene.n_def=" + "9" * 100_000],
    ["replay", "--baseline", "greedy", "--out", "y" * 100_000],
    ["compare", "--methods", "y" * 100_000],
])
def test_huge_arguments_are_not_echoed_in_full(argv, capsys):
    code, _, err = run(argv, capsys)
    assert len(one_clean_line(code, err)) < 600


def test_replay_of_a_file_says_it_is_a_file(tmp_path, capsys):
    (tmp_path / "FILE").write_text("not a run")
    for argv in (["replay", "FILE"], ["evaluate", "FILE"], ["train", "--resume", "FILE"],
                 ["plot", "FILE"]):
        code, _, err = run(argv, capsys)
        assert "is a file" in one_clean_line(code, err)


def _torch_loading(pid: int) -> bool:
    try:
        return "libtorch" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


def _interruptible():
    """As from a terminal: SIGINT at its default (a pytest-xdist worker ignores it, and an
    ignored signal stays ignored in the processes it starts)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc")
@pytest.mark.parametrize("when", ["importing torch", "playing"])
def test_ctrl_c_is_one_line(when, tmp_path):
    """SIGINT while the tool still imports torch (its first seconds) or while it plays:
    exit 130, one line, and the evaluation folder it had made is gone again."""
    env = dict(os.environ, OMP_NUM_THREADS="1", MRPM_RUNS_DIR=str(tmp_path / "runs"))
    out = tmp_path / "ev"
    proc = subprocess.Popen([sys.executable, "-m", "mrpm_cli", "evaluate", "--baseline",
                             "greedy", "-n", "1000000", "-q", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_interruptible)
    ready = (lambda: _torch_loading(proc.pid)) if when == "importing torch" else out.exists
    deadline = time.time() + 120
    while not ready() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.005)
    if when == "playing":
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and err == "mrpm: aborted\n", (proc.returncode, err)
    assert not out.exists() and not (tmp_path / "runs").exists()


# ------------------------------------------------------------- folders: one claim

def test_every_writer_refuses_a_foreign_or_other_folder(trained, tmp_path, capsys):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    code, _, err = run(["evaluate", "--baseline", "static", "-n", "4", "-q", "--out",
                        str(tmp_path / "ev")], capsys)
    assert code == 0, err
    evaluation = tmp_path / "ev"
    sweep = tmp_path / "sw"
    sweep.mkdir()
    (sweep / "sweep.yaml").write_text("command: ablate\n")
    cases = [
        (["evaluate", "--baseline", "static", "-n", "4", "--out", str(foreign)], "other files"),
        (["evaluate", str(trained), "-n", "4", "--out", str(foreign)], "other files"),
        (["train", "--preset", "smoke", "--out", str(foreign)], "other files"),
        (["train", "--preset", "smoke", "--out", str(evaluation)], "holds an evaluation"),
        (["train", "--preset", "smoke", "--out", str(sweep)], "holds a sweep"),
        (["train", "--preset", "smoke", "--out", str(trained)], "already holds a run"),
        (["train", "--resume", str(evaluation)], "not a run folder"),
        (["train", "--resume", str(sweep)], "not a run folder"),
        (["evaluate", str(evaluation)], "not a run folder"),
        (["evaluate", "--baseline", "static", "-n", "4", "--out", str(sweep)], "holds a sweep"),
        (["compare", "--methods", "greedy", "-n", "4", "--out", str(foreign)], "not a sweep folder"),
        (["compare", "--methods", "greedy", "-n", "4", "--out", str(trained)], "holds a training run"),
        (["compare", "--methods", "greedy", "-n", "4", "--out", str(evaluation)], "holds an evaluation"),
        (["compare", "--methods", "greedy", "-n", "4", "--out", str(sweep)], "'ablate'"),
        (["ablate", "--preset", "smoke", "--rewards", "u", "-n", "4", "--out", str(foreign)], "not a sweep folder"),
    ]
    before = tree(tmp_path, trained)
    for argv, message in cases:
        code, _, err = run([*argv, "-q"], capsys)
        assert message in one_clean_line(code, err), argv
    assert tree(tmp_path, trained) == before


def test_failing_commands_leave_no_folder(tmp_path, runs_dir, capsys):
    """Bad input found only once the command runs (agents that cannot be placed): the
    folders it made are removed again, default ones and --out alike."""
    bad = ["--set", "scene.def_spawn=[0, 0]"]
    for argv in (["evaluate", "--baseline", "static", "-n", "4", "-q", *bad, "--out",
                  str(tmp_path / "a" / "b")],
                 ["train", "--preset", "smoke", "-g", "1", "-q", *bad]):
        code, _, err = run(argv, capsys)
        assert "cannot place the agents" in one_clean_line(code, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_re_evaluation_replaces_an_evaluation(tmp_path, capsys):
    for baseline in ("static", "drift"):
        code, _, err = run(["evaluate", "--baseline", baseline, "-n", "4", "-q", "--out",
                            str(tmp_path / "ev")], capsys)
        assert code == 0, err
    assert yaml.safe_load((tmp_path / "ev" / "meta.yaml").read_text())["kind"] == "evaluate-baseline"
    with h5py.File(tmp_path / "ev" / "eval.h5") as f:
        assert f.attrs["policy"] == "drift"
    assert sorted(p.name for p in (tmp_path / "ev").iterdir()) == [
        "command.txt", "config.yaml", "eval.h5", "meta.yaml"]


# ------------------------------------------------------------- property-based tests

KEYS = [(section, f.name) for section, cls in config_module._section_types(Config).items()
        for f in config_module.fields(cls)]
NASTY_TEXT = st.sampled_from([".inf", "-.inf", ".nan", "1e400", "-1e400", "1e-400", "9" * 400,
                              "1e999999", "[", "{a: 1}", "[1, [2]]", "~", "''", "yes", "0x7f",
                              "1_000", "-0", "1e-1", "2E+2", "\x00", "é", "[[[[[[[[]]]]]]]]"])
VALUES = st.one_of(
    st.integers(), st.floats(allow_nan=True, allow_infinity=True).map(repr), NASTY_TEXT,
    st.text(max_size=30), st.lists(st.floats(allow_nan=True), max_size=3).map(str))


def _check_valid(cfg: Config) -> None:
    """What the validation promises of every config it lets through."""
    import math

    for section in cfg.to_dict().values():
        for value in section.values():
            for v in value if isinstance(value, list) else [value]:
                if isinstance(v, float):
                    assert math.isfinite(v) and abs(v) <= config_module.FLOAT_LIMIT
                elif isinstance(v, int) and not isinstance(v, bool):
                    assert abs(v) <= config_module.INT_LIMIT
    assert 1 <= cfg.scene.n_def <= MAX_TEAM and 1 <= cfg.scene.n_int <= MAX_TEAM
    assert 1 <= cfg.scene.n_steps <= MAX_STEPS


def _error_is_one_line(exc: ConfigError) -> None:
    message = str(exc)
    assert "\n" not in message and 0 < len(message) < 1000, message[:2000]


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.lists(st.tuples(st.sampled_from(KEYS), VALUES), min_size=1, max_size=4))
def test_random_overrides_are_valid_or_one_line_errors(assignments):
    overrides = [f"{s}.{k}={v}" for (s, k), v in assignments]
    try:
        cfg = build_config("2v3", overrides=overrides)
    except ConfigError as exc:
        _error_is_one_line(exc)
    else:
        _check_valid(cfg)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.one_of(st.text(max_size=40),
                 st.tuples(st.integers(-5, 10 ** 40), st.integers(-5, 10 ** 40)).map(
                     lambda t: f"{t[0]}v{t[1]}")))
def test_random_cases_are_valid_or_one_line_errors(case):
    try:
        cfg = load_config(None, case, None)
    except ConfigError as exc:
        _error_is_one_line(exc)
    else:
        _check_valid(cfg)


YAML_LEAVES = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=10))
SECTION = st.dictionaries(st.sampled_from([k for _, k in KEYS] + ["bogus"]),
                          st.one_of(YAML_LEAVES, st.lists(YAML_LEAVES, max_size=3)), max_size=5)
PRESET = st.one_of(st.dictionaries(st.sampled_from(["scene", "reward", "net", "maddpg", "de",
                                                    "train", "eval", "bogus"]),
                                   st.one_of(SECTION, YAML_LEAVES), max_size=4),
                   YAML_LEAVES, st.lists(YAML_LEAVES, max_size=3))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(PRESET)
def test_random_presets_are_valid_or_one_line_errors(data):
    try:
        cfg = from_dict(data).validate()
    except ConfigError as exc:
        _error_is_one_line(exc)
    else:
        _check_valid(cfg)


@FAST
@given(text=st.text(max_size=300))
def test_random_preset_files_through_the_cli(text, tmp_path, capsys):
    """Any text as a preset file: a run, or exit 2 with one line; a bad one writes nothing."""
    preset = tmp_path / "p.yaml"
    preset.write_bytes(text.encode("utf-8", "surrogatepass"))
    before = tree(tmp_path)
    try:
        cfg = load_preset(preset)
        cfg.validate()
    except ConfigError:
        code, _, err = run(["evaluate", "--baseline", "static", "-n", "4", "-q",
                            "--preset", str(preset)], capsys)
        one_clean_line(code, err)
        assert tree(tmp_path) == before


BAD_SET = st.tuples(st.sampled_from(KEYS), st.sampled_from(
    [".inf", "-.inf", ".nan", "1e400", "9" * 30, "-" + "9" * 30, "1e-300", "[1, 2, 3]",
     "{x: 1}", "nope", "-1e7", "1e7"])).map(lambda t: f"{t[0][0]}.{t[0][1]}={t[1]}")


def _bad(overrides) -> bool:
    try:
        build_config("2v3", overrides=overrides)
    except ConfigError:
        return True
    return False


@FAST
@given(overrides=st.lists(BAD_SET, min_size=1, max_size=3).filter(_bad),
       command=st.sampled_from(["evaluate", "train", "validate-intruders", "replay", "compare"]))
def test_bad_set_values_through_the_cli(overrides, command, tmp_path, runs_dir, capsys):
    argv = {"evaluate": ["evaluate", "--baseline", "static", "-n", "4"],
            "train": ["train"],  # no -g: it could mend a bad train.generations
            "validate-intruders": ["validate-intruders", "--case", "2v3", "-n", "4"],
            "replay": ["replay", "--baseline", "static", "--case", "2v3"],
            "compare": ["compare", "--methods", "greedy", "-n", "4"]}[command]
    before = tree(tmp_path)
    code, out, err = run([*argv, "-q" if command != "replay" else "--json",
                          *[a for o in overrides for a in ("--set", o)]], capsys)
    one_clean_line(code, err)
    assert out == "" and tree(tmp_path) == before


def _bad_case(case: str) -> bool:
    try:
        load_config(None, case, None)
    except ConfigError:
        return True
    return False


@FAST
@given(case=st.one_of(st.text(max_size=25), st.integers(65, 10 ** 30).map(lambda n: f"{n}v3"),
                      st.integers(0, 10 ** 30).map(lambda n: f"2v{n}" if n > 64 or n == 0 else "0v1"))
       .filter(_bad_case))
def test_bad_cases_through_the_cli(case, tmp_path, capsys):
    before = tree(tmp_path)
    for argv in (["evaluate", "--baseline", "static", "-n", "4", "-q"],
                 ["train", "--preset", "smoke", "-g", "1", "-q"],
                 ["compare", "--methods", "greedy", "-n", "4", "-q"]):
        code, _, err = run([*argv, "--case", case], capsys)
        one_clean_line(code, err)
    assert tree(tmp_path) == before


def _paths(base: Path):
    """Paths the file system refuses, or that are not folders of the wanted kind."""
    name = st.text(st.characters(blacklist_categories=["Cs"], blacklist_characters="/\x00"),
                   min_size=1, max_size=12).filter(lambda n: n not in (".", ".."))
    long = st.integers(256, 400).map(lambda n: "n" * n)
    return st.one_of(
        st.tuples(st.lists(name, max_size=2), long).map(lambda t: base.joinpath(*t[0], t[1])),
        name.map(lambda n: base / "FILE" / n),  # through a file
        name.map(lambda n: base / (n + "\x00")),  # a NUL character
        st.just(base / "FILE"), st.just(base / "mine"),
        st.integers(4200, 4500).map(lambda n: base.joinpath(*["d" * 200] * (n // 200))),
    )


def _setup_paths(base: Path) -> None:
    (base / "FILE").write_text("a file")
    (base / "mine").mkdir(exist_ok=True)
    (base / "mine" / "notes.txt").write_text("keep me")


@FAST
@given(data=st.data(), command=st.sampled_from(["evaluate-out", "train-out", "compare-out",
                                                  "plot-out", "replay-out", "evaluate-run",
                                                  "replay-run", "plot-run", "resume", "preset"]))
def test_bad_paths_through_the_cli(data, command, tmp_path, trained, capsys):
    _setup_paths(tmp_path)
    path = str(data.draw(_paths(tmp_path)))
    argv = {"evaluate-out": ["evaluate", "--baseline", "static", "-n", "4", "-q", "--out", path],
            "train-out": ["train", "--preset", "smoke", "-g", "1", "-q", "--out", path],
            "compare-out": ["compare", "--methods", "greedy", "-n", "4", "-q", "--out", path],
            "plot-out": ["plot", str(trained), "--out", path + ("" if path.endswith("mine") else ".png")],
            "replay-out": ["replay", "--baseline", "static", "--out",
                           path + ("" if path.endswith("mine") else ".png")],
            "evaluate-run": ["evaluate", path, "-n", "4", "-q"],
            "replay-run": ["replay", path],
            "plot-run": ["plot", path],
            "resume": ["train", "--resume", path, "-q"],
            "preset": ["evaluate", "--baseline", "static", "-n", "4", "-q", "--preset", path]}[command]
    if command in ("plot-out", "replay-out") and path.endswith("FILE"):
        return  # FILE.png is a fine new figure
    before = tree(tmp_path, trained)
    code, _, err = run(argv, capsys)
    one_clean_line(code, err)
    assert tree(tmp_path, trained) == before


def test_preset_that_is_a_folder(tmp_path, capsys):
    (tmp_path / "p.yaml").mkdir()
    code, _, err = run(["evaluate", "--baseline", "static", "--preset", str(tmp_path / "p.yaml")],
                       capsys)
    assert "preset file not found" in one_clean_line(code, err)
