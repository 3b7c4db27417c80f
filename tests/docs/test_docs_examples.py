"""The docs' examples run, and the figures they print are the ones the docs show (issue 23): the
reference throw of docs/robot.md through `mimic plan` and `mimic sim-throw`, its Python example,
and the commands and durations the README and the docs give."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shlex
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from mimic.cli import app
from tests.conftest import REPO

DOCS = REPO / "docs"


def _block_after(text: str, marker: str, lang: str) -> str:
    """The first ```lang block after ``marker`` in ``text``."""
    at = text.index(marker)
    m = re.compile(rf"```{lang}\n(.*?)```", re.S).search(text, at)
    assert m is not None, f"no ```{lang} block after {marker!r}"
    return m.group(1)


def _flat(text: str) -> str:
    return " ".join(text.replace("`", "").split())


@pytest.fixture
def reference_plan(tmp_path, monkeypatch) -> Path:
    """plan.csv of the reference throw, made with the command docs/robot.md gives."""
    robot = (DOCS / "robot.md").read_text()
    cmd = _block_after(robot, "Example output, for the reference throw", "bash").splitlines()[0]
    code = re.fullmatch(r'\.venv/bin/python -c "(.*)"', cmd)
    assert code is not None, cmd
    monkeypatch.chdir(tmp_path)
    exec(code.group(1), {})  # noqa: S102 - the docs' own one-liner
    return tmp_path / "plan.csv"


def _run(argv: list[str]) -> str:
    res = CliRunner().invoke(app, argv, terminal_width=200)
    assert res.exit_code == 0, res.output
    return res.output


def test_robot_md_retime_example_prints_what_it_shows(reference_plan):
    robot = (DOCS / "robot.md").read_text()
    shown = _block_after(robot, "Example output, for the reference throw", "text")
    out = _run(["plan", "plan.csv", "--method", "retime", "--out", "traj-retime.json"])
    assert out.splitlines()[: len(shown.splitlines())] == shown.splitlines()


def test_robot_md_exact_refusal_is_the_one_quoted(reference_plan):
    robot = (DOCS / "robot.md").read_text()
    quoted = re.search(r"refuses: `(error: plan\.csv: exact timing.*?)`\.", robot, re.S)
    assert quoted is not None
    res = CliRunner().invoke(app, ["plan", "plan.csv", "--method", "exact", "--out", "t.json"])
    assert res.exit_code == 1
    assert _flat(res.output) == _flat(quoted.group(1))


def test_robot_md_sim_throw_example_prints_what_it_shows(reference_plan):
    robot = (DOCS / "robot.md").read_text()
    shown = _block_after(robot, "For the reference throw (`plan.csv`", "text").splitlines()
    assert shown[0].startswith("$ mimic plan plan.csv --method exact --scale-to-fit")
    _run(["plan", "plan.csv", "--method", "exact", "--scale-to-fit", "--out", "traj.json"])
    out = _run(["sim-throw", "traj.json"]).splitlines()
    for want, got in zip(shown[1:-1], out, strict=False):
        assert got == want
    # the last line's wall time depends on the machine; the simulated time does not
    assert out[len(shown) - 2].split(" in ")[0] == shown[-1].split(" in ")[0]


def test_robot_md_python_example_runs(reference_plan):
    robot = (DOCS / "robot.md").read_text()
    code = _block_after(robot, "## Python", "python")
    exec(code, {})  # noqa: S102 - the docs' own example
    assert (reference_plan.parent / "traj.json").is_file()
    assert (reference_plan.parent / "throw.script").is_file()


def test_no_doc_runs_a_benchmark_outside_the_venv():
    for page in [REPO / "README.md", *DOCS.glob("*.md")]:
        for n, line in enumerate(page.read_text().splitlines(), 1):
            bare = re.search(r"(?<![/\w.])python3? (benchmarks/|-m mimic)", line)
            if bare:
                pytest.fail(f"{page.name}:{n}: `python` outside the venv: {line.strip()}")


def test_readme_offers_the_quick_demo():
    readme = (REPO / "README.md").read_text()
    assert "mimic demo --quick" in readme


def test_small_sweep_has_one_duration():
    """The small sweep's duration is stated once (docs/sweeps.md); the spec and the other pages
    say the same or nothing."""
    sweeps = (DOCS / "sweeps.md").read_text()
    m = re.search(r"sweeps/small\.toml --out small-sweep +# 4 runs, about (\d+) s", sweeps)
    assert m is not None, "docs/sweeps.md gives the small sweep's duration in seconds"
    spec = (REPO / "sweeps" / "small.toml").read_text()
    assert f"about {m.group(1)} s" in spec
    for page in [REPO / "README.md", *DOCS.glob("*.md")]:
        text = page.read_text()
        for claim in ("a few minutes", "about a minute"):
            for hit in re.finditer(re.escape(claim), text):
                near = text[max(0, hit.start() - 200) : hit.end()]
                assert "small" not in near, f"{page.name}: {near!r}"


def test_robot_md_throw_example_prints_what_it_shows(tmp_path, monkeypatch):
    robot = (DOCS / "robot.md").read_text()
    shown = _block_after(robot, "`mimic plan --method throw` prints", "text").splitlines()
    cmd = shown[0].removeprefix("$ mimic ").split()
    assert cmd[:2] == ["plan", "tests/data/throws/readme-target.csv"]
    monkeypatch.chdir(REPO)
    out_path = tmp_path / "traj.json"
    out = _run([*cmd[:-1], str(out_path)]).splitlines()
    assert out[: len(shown) - 1] == shown[1:]


# ------------------------------------------------------------------ every example of every page
#
# Every shell command and Python block of README.md and docs/*.md is either run below (on small
# inputs: the sizes shrunk by `_shrink`, the files made by the pages' own earlier commands) or
# listed in NOT_RUN with the reason; every one of them parses (`bash -n`, `compile`).

PAGES = [REPO / "README.md", *sorted(DOCS.glob("*.md"))]
_FENCE = re.compile(r"^```(bash|console|python)\n(.*?)^```", re.S | re.M)


@dataclass(frozen=True)
class Example:
    """One fenced block of a page: its language, code and first line number."""

    page: str
    lang: str
    code: str
    line: int

    @property
    def key(self) -> str:
        """How NOT_RUN and PY_RUNS name a Python block: page and its first line."""
        return f"{self.page}: {self.code.splitlines()[0]}"


def examples(page: Path) -> list[Example]:
    text = page.read_text()
    return [
        Example(page.name, m.group(1), m.group(2), text[: m.start()].count("\n") + 1)
        for m in _FENCE.finditer(text)
    ]


def shell_commands(ex: Example) -> list[str]:
    """The block's commands, one string each without its comment: backslash continuations
    joined; in a console block only the `$ ` lines (the others are output)."""
    lines = ex.code.replace("\\\n", " ").splitlines()
    if ex.lang == "console":
        lines = [ln[2:] for ln in lines if ln.startswith("$ ")]
    out = []
    for ln in lines:
        cmd = " ".join(re.sub(r"\s+#\s.*$", "", ln).split())
        if cmd and not cmd.startswith("#"):
            out.append(cmd)
    return out


def console_outputs(ex: Example) -> list[tuple[str, list[str]]]:
    """(command, the lines shown below it) of a console block."""
    pairs: list[tuple[str, list[str]]] = []
    for ln in ex.code.splitlines():
        if ln.startswith("$ "):
            pairs.append((" ".join(re.sub(r"\s+#\s.*$", "", ln[2:]).split()), []))
        elif pairs:
            pairs[-1][1].append(ln)
    return pairs


#: Commands and Python blocks no test here runs, and why (hours, another machine, a GUI, or a
#: test elsewhere that runs them). Each still parses.
NOT_RUN = {
    "make demo": "creates .venv and runs the full demo (4 min); its --quick form runs in "
    "tests/end_to_end/test_demo.py",
    "make test": "the whole suite: what CI (.ci/run) runs",
    "make install && .venv/bin/mimic demo --quick --out /tmp/demo": "runs in "
    "tests/end_to_end/test_demo.py (slow: 45 s), through the same CLI",
    "mimic demo --out demo-out": "the full demo, 4 minutes on 2 cores; the --quick form runs in "
    "tests/end_to_end/test_demo.py",
    "mimic demo --quick --out /tmp/demo": "runs in tests/end_to_end/test_demo.py (slow: 45 s)",
    "make lint": "CI's own step (.ci/run runs make lint)",
    "make bench": "every benchmark, minutes; benchmarks print figures, they do not assert",
    """make test PYTEST_ARGS="-m 'not slow'\"""": "runs this suite itself",
    ".venv/bin/python -m mimic.config_reference > docs/config.md": (
        "tests/foundation/test_config_reference.py checks docs/config.md is what it renders"
    ),
    "mimic report paper-sweep": "needs the 84-run paper sweep (43 min on 2 cores)",
    "mimic sweep sweeps/paper.toml --out paper-sweep --workers 2": "the paper's 84 runs, 43 min; "
    "its run count is checked with --dry-run",
    "mimic sweep sweeps/paper.toml --out paper-sweep --backend ray --address ray://head:10001": (
        "needs a Ray cluster at ray://head:10001 (tests/evaluation/test_ray_cluster.py starts a "
        "local one)"
    ),
    ".venv/bin/python -m pip install -e '.[lerobot]'": "installs an extra (~780 MB); .ci/run "
    "installs what the export tests need",
    ".venv/bin/python -m pip install -e '.[rerun]'": "installs an extra; .ci/run installs it",
    "rerun throw.rrd": "opens the rerun viewer (a GUI)",
    "ros2 action send_goal /scaled_joint_trajectory_controller/follow_joint_trajectory "
    'control_msgs/action/FollowJointTrajectory "$(cat goal.yaml)"': "needs ROS 2 and the UR "
    "driver; tests/robot/test_ros2_export.py reads the goal back",
    "mimic plan PLAN.csv --out TRAJ.json [--urscript throw.script] [--config robot.toml] "
    "[--method throw|retime|exact] [--scale-to-fit] [--dataset DATASET_OR_RUN] [--drag-k K]": (
        "a synopsis, not a command"
    ),
    "mimic place DATASET_OR_RUN [--config robot.toml] [--out robot.toml] [--targets 30] "
    "[--no-check]": "a synopsis, not a command",
    "mimic sim-throw TRAJ.json [--target X Y Z] [--video throw.mp4] [--out result.json]": (
        "a synopsis, not a command"
    ),
    # robot.md's reference throw: the tests above run these and compare their output
    '.venv/bin/python -c "from mimic.robot.reference import reference_throw; from mimic.plan '
    "import write_plan_csv; write_plan_csv(reference_throw(), 'plan.csv')\"": "the "
    "reference_plan fixture above runs it",
    "mimic plan plan.csv --method retime --out traj-retime.json": "test_robot_md_retime_example_"
    "prints_what_it_shows above",
    "robot.md: from mimic.plan import read_plan_csv": "test_robot_md_python_example_runs above",
}

#: Sizes a doc gives for a real run, and what the tests run instead (the command is the same).
SMALL = {"--demos": 4, "--epochs": 2, "--hidden": 16, "--targets": 3}


def _shrink(argv: list[str], demos: int = SMALL["--demos"]) -> list[str]:
    out = list(argv)
    for i, a in enumerate(out[:-1]):
        if a in SMALL:
            out[i + 1] = str(min(int(out[i + 1]), demos if a == "--demos" else SMALL[a]))
    return out


def _mimic(cmd: str, demos: int = SMALL["--demos"], ok: bool = True) -> str:
    """Run one documented `mimic ...` command (sizes shrunk) through the CLI; its output."""
    argv = shlex.split(cmd)
    assert argv[0] in ("mimic", ".venv/bin/mimic"), cmd
    # 80 columns, as through a pipe or make: what the docs show
    res = CliRunner().invoke(
        app, _shrink(argv[1:], demos), terminal_width=80, env={"COLUMNS": "80"}
    )
    if ok:
        assert res.exit_code == 0, f"{cmd}\n{res.output}"
    return res.output


def page_commands(name: str) -> list[str]:
    """The commands of a page that a test runs (those not in NOT_RUN), in order."""
    page = REPO / name if name == "README.md" else DOCS / name
    cmds = [c for ex in examples(page) if ex.lang != "python" for c in shell_commands(ex)]
    return [c for c in cmds if c not in NOT_RUN]


def run_page(name: str, demos: int = SMALL["--demos"]) -> dict[str, str]:
    """Every command of the page a test runs, in the current folder; each one's output."""
    return {cmd: _mimic(cmd, demos) for cmd in page_commands(name)}


_SHAPE = re.compile(r"^(\w+) = .*#\s*\[([\w, ]+)\]")


def run_python(ex: Example, given: dict[str, Any] | None = None, **sizes: int) -> dict[str, Any]:
    """Exec a Python block (keyword sizes shrunk: ``epochs=300`` to ``sizes['epochs']``); check
    each shape its comments claim (``x = ...  # [1, 151, 12]``; a letter matches any size)."""
    code = ex.code
    for kw, value in sizes.items():
        code = re.sub(rf"\b{kw}=\d+", f"{kw}={value}", code)
    ns: dict[str, Any] = dict(given or {})
    exec(compile(code, f"{ex.page}:{ex.line}", "exec"), ns)  # noqa: S102 - the docs' own example
    for ln in ex.code.splitlines():
        m = _SHAPE.match(ln)
        if m:
            want = [d.strip() for d in m.group(2).split(",")]
            got = np.shape(ns[m.group(1)])
            assert len(got) == len(want), f"{ex.page}: {ln}: shape {got}"
            for g, w in zip(got, want, strict=True):
                assert not w.isdigit() or int(w) == g, f"{ex.page}: {ln}: shape {got}"
    return ns


def python_example(page: str, first_line: str) -> Example:
    (ex,) = [e for e in examples(DOCS / page) if e.key == f"{page}: {first_line}"]
    return ex


#: The Python blocks the tests below run (page: first line).
PY_RUNS = {
    "architecture.md: from mimic.mocap_sim import SimConfig, simulate_session, simulate_to_file",
    "robot.md: from mimic.robot_sim import simulate_throw",
    "simulator.md: from mimic.mocap_sim import SimConfig, simulate_session, simulate_to_file, "
    "write_session",
    "training.md: from mimic.policies import TrainConfig, train, load",
}
#: The pages whose commands the tests below run (all but those in NOT_RUN).
PAGE_RUNS = {
    "README.md",
    "evaluation.md",
    "export.md",
    "preprocessing.md",
    "recordings.md",
    "robot.md",
    "simulator.md",
    "sweeps.md",
    "training.md",
}


def test_every_example_is_run_or_listed() -> None:
    every_cmd, every_py = set(), set()
    for page in PAGES:
        for ex in examples(page):
            if ex.lang == "python":
                every_py.add(ex.key)
                assert ex.key in PY_RUNS or ex.key in NOT_RUN, f"{ex.page}:{ex.line} not run"
                continue
            for cmd in shell_commands(ex):
                every_cmd.add(cmd)
                if cmd not in NOT_RUN:
                    assert page.name in PAGE_RUNS, f"{page.name}:{ex.line}: {cmd!r} not run"
    stale = set(NOT_RUN) - every_cmd - every_py
    assert not stale, f"NOT_RUN names examples no page has: {stale}"
    assert PY_RUNS <= every_py, PY_RUNS - every_py


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_example_parses(page: Path) -> None:
    for ex in examples(page):
        if ex.lang == "python":
            compile(ex.code, f"{page.name}:{ex.line}", "exec")
            continue
        script = "\n".join(shell_commands(ex))
        res = subprocess.run(["bash", "-n"], input=script, capture_output=True, text=True)
        assert res.returncode == 0, f"{page.name}:{ex.line}: {res.stderr}"


@pytest.fixture(scope="module")
def tour(tmp_path_factory) -> Path:
    """The README's tour run in a folder (12 demonstrations, 2 epochs): session.bag, dataset/,
    runs/gru, plan.csv, traj.json, throw.script, result.json; the other pages start from it."""
    where = tmp_path_factory.mktemp("tour")
    old = os.getcwd()
    os.chdir(where)
    try:
        shutil.copytree(REPO / "sweeps", where / "sweeps")
        cmds = page_commands("README.md")
        for cmd in cmds:
            if cmd.startswith("mimic sweep "):  # the small sweep (50 s) runs in a slow test
                cmd = f"{cmd} --dry-run"
            if cmd.startswith("mimic report "):
                continue
            _mimic(cmd, demos=12)
    finally:
        os.chdir(old)
    return where


def _workdir(tour: Path, tmp_path: Path, monkeypatch, *names: str) -> Path:
    """A fresh folder with copies of these outputs of the tour, as the current folder."""
    for name in names:
        src = tour / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, tmp_path / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_readme_tour_writes_what_it_says(tour) -> None:
    for name in ("session.bag.truth.json", "dataset/dataset.json", "runs/gru/run.json"):
        assert (tour / name).is_file(), name
    for name in ("runs/gru/metrics-val.json", "plan.csv", "traj.json", "throw.script"):
        assert (tour / name).is_file(), name
    assert json.loads((tour / "result.json").read_text())["outcome"]


def test_export_md_runs_and_prints_what_it_shows(tour, tmp_path, monkeypatch) -> None:
    _workdir(tour, tmp_path, monkeypatch, "session.bag", "dataset", "traj.json")
    page = (DOCS / "export.md").read_text()
    shown = _block_after(page, "## LeRobot out", "bash").splitlines()[1].removeprefix("# ")
    for cmd in page_commands("export.md"):
        if cmd.startswith("mimic view "):
            pytest.importorskip("rerun", reason="rerun-sdk (the rerun extra) is not installed")
        out = _mimic(cmd)
        if "--format lerobot" in cmd:  # on the tour's 12-demonstration dataset
            assert out.strip() == shown


def test_recordings_md_prints_what_it_shows(real_dir, tmp_path, monkeypatch) -> None:
    from mimic.mocap_sim import simulate_to_file
    from mimic.recording import read_recording
    from mimic.recording.paper_csv import write_paper_csv

    for f in real_dir.iterdir():
        (tmp_path / f.name).symlink_to(f)
    (tmp_path / "notes.txt").write_text("not a recording\n")
    # demo_000.csv: the first 1.5 s (180 frames) of a simulated session, in the paper's layout
    simulate_to_file(
        tmp_path / "s.csv", 2, seed=4, fmt="motive-csv", dropout_rate=0.0, occlusions_per_min=0.0
    )
    tracks = read_recording(tmp_path / "s.csv").bodies
    cut = [
        dataclasses.replace(
            t, times=t.times[:180], positions=t.positions[:180], orientations=t.orientations[:180]
        )  # fmt: skip
        for t in (tracks[n] for n in ("TrashPickup", "Bottle", "CatchNet"))
    ]
    write_paper_csv(tmp_path / "demo_000.csv", cut)
    monkeypatch.chdir(tmp_path)
    for ex in examples(DOCS / "recordings.md"):
        for cmd, shown in console_outputs(ex):
            out = _mimic(cmd, ok=not shown[0].startswith("error:")).splitlines()
            if cmd.split()[2:3] == ["--json"] or cmd.startswith("mimic inspect --json"):
                _check_json_shown(cmd, shown, "\n".join(out))
            else:
                assert [ln.rstrip() for ln in out] == [ln.rstrip() for ln in shown], cmd


def _json_values(node: Any, into: dict[str, list[Any]]) -> dict[str, list[Any]]:
    """Every value of every key anywhere in a JSON document."""
    if isinstance(node, dict):
        for k, v in node.items():
            into.setdefault(k, []).append(v)
            _json_values(v, into)
    elif isinstance(node, list):
        for v in node:
            _json_values(v, into)
    return into


def _shows(text: str, value: Any) -> bool:
    """Whether a value the doc shows as ``text`` is ``value``: a string exactly, a number to the
    digits shown (``120.0`` is 119.99999999999999, not 120.06)."""
    if text.startswith('"'):
        return value == json.loads(text)
    if text in ("true", "false"):
        return value is (text == "true")
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(float(text) - value) <= 0.5 * 10.0**-decimals


def _check_json_shown(cmd: str, shown: list[str], out: str) -> None:
    """Every `"key": value` the doc shows (it elides the rest with ...) is in the output."""
    values = _json_values(json.loads(out), {})
    pairs = re.findall(r'"([\w ]+)": ("[^"]*"|-?[\d.]+|true|false)', " ".join(shown))
    assert pairs, cmd
    for key, text in pairs:
        assert any(_shows(text, v) for v in values.get(key, [])), (
            f"{cmd}: the doc shows {key} {text}, the output has {values.get(key)}"
        )


def test_sweeps_md_counts_its_runs() -> None:
    sweeps = (DOCS / "sweeps.md").read_text()
    claims = re.findall(r"sweeps/(\w+)\.toml.*?(\d+)[ -]runs?\b", sweeps)
    assert {spec for spec, _ in claims} == {"small", "paper"}, claims
    for spec, n in claims:
        out = CliRunner().invoke(
            app, ["sweep", f"{REPO}/sweeps/{spec}.toml", "--out", "x", "--dry-run"],
            terminal_width=200,
        )  # fmt: skip
        assert out.exit_code == 0, out.output
        assert re.search(rf"\b{n} runs \(", out.output), f"{spec}.toml: not {n} runs"
    for cmd in page_commands("sweeps.md"):
        if cmd == "mimic sweep sweeps/small.toml --out small-sweep":
            continue  # the README's small sweep: test_sweeps_md_small_sweep_and_report_run
        assert "--dry-run" in cmd, f"sweeps.md: {cmd!r}: run it here or list it in NOT_RUN"
        _mimic(cmd.replace("sweeps/", f"{REPO}/sweeps/"))


@pytest.mark.slow
def test_sweeps_md_small_sweep_and_report_run(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    shutil.copytree(REPO / "sweeps", tmp_path / "sweeps")
    for cmd in page_commands("README.md"):
        if cmd.startswith(("mimic sweep ", "mimic report ")):
            _mimic(cmd)
    index = tmp_path / "sweep" / "report" / "index.html"
    assert index.is_file()
    from mimic.end_to_end.browser import find_chromium, measure_layout

    if find_chromium() is not None:  # tests/evaluation/test_report_layout.py fails in CI without it
        layout = measure_layout(index)
        assert layout.overflowing_tables() == [] and layout.shrunk_images() == []


def test_training_md_runs(tour, tmp_path, monkeypatch) -> None:
    _workdir(tour, tmp_path, monkeypatch, "dataset")
    run_page("training.md")
    # the defaults a comment claims are the ones the run records
    page = (DOCS / "training.md").read_text()
    claim = re.search(r"--model mlp .*--out runs/mlp\s+# lr ([\d.e-]+), batch (\d+)", page)
    assert claim is not None
    hyper = json.loads(Path("runs/mlp/run.json").read_text())["hyperparameters"]
    assert (hyper["lr"], hyper["batch_size"]) == (float(claim.group(1)), int(claim.group(2)))
    ex = python_example("training.md", "from mimic.policies import TrainConfig, train, load")
    shutil.rmtree("runs/gru")  # the block trains it again
    ns = run_python(
        ex, {"targets": [[-1.6, 0.1, -1.0]], "target": [-1.6, 0.1, -1.0]}, epochs=2, hidden=16
    )
    assert ns["traj"].shape == (1, 151, 12)


def test_evaluation_md_runs(tour, tmp_path, monkeypatch) -> None:
    _workdir(tour, tmp_path, monkeypatch, "dataset", "runs")
    Path("eval.toml").write_text('split = "val"\n')
    run_page("evaluation.md")
    assert json.loads(Path("eval/metrics.json").read_text())


def test_robot_md_runs(tour, tmp_path, monkeypatch) -> None:
    _workdir(tour, tmp_path, monkeypatch, "dataset", "runs", "plan.csv")
    run_page("robot.md")
    assert Path("goal.yaml").is_file() and Path("throw_bag").is_dir()
    ns = run_python(python_example("robot.md", "from mimic.robot_sim import simulate_throw"))
    assert ns["r"].landing_point is not None


def test_simulator_md_runs(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    run_page("simulator.md", demos=3)
    first = (
        "from mimic.mocap_sim import SimConfig, simulate_session, simulate_to_file, write_session"
    )
    ex = python_example("simulator.md", first)
    ex = dataclasses.replace(ex, code=ex.code.replace('"take.csv", 20,', '"take.csv", 3,'))
    ns = run_python(ex, demos=3)
    assert len(ns["truth"]["demos"]) == 3


@pytest.mark.slow
def test_preprocessing_md_runs(tour, tmp_path, monkeypatch) -> None:
    _workdir(tour, tmp_path, monkeypatch, "session.bag")
    for name in ("a.bag", "b.mcap", "take.csv"):  # the formats follow the names
        _mimic(f"mimic simulate {name} --demos 3 --seed 1")
    page = (DOCS / "preprocessing.md").read_text()
    Path("session.toml").write_text(re.search(r"```toml\n(.*?)```", page, re.S).group(1))
    for n, cmd in enumerate(page_commands("preprocessing.md")):
        _mimic(cmd.replace("--out dataset/", f"--out dataset-{n}/"))


@pytest.mark.slow
def test_architecture_md_python_runs(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    first = "from mimic.mocap_sim import SimConfig, simulate_session, simulate_to_file"
    ns = run_python(python_example("architecture.md", first), n_demos=12, hidden=32)
    assert ns["features"].shape == (1, 151, 12)
