"""The command line as its ecosystem expects it (clig.dev, click/typer): version, help, completion,
examples that run, and one stream policy for every command (data on stdout, messages on stderr)."""

from __future__ import annotations

import inspect
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import typer
import yaml
from typer.testing import CliRunner

import mlflc
from conftest import FIG09, PAPER, ROOT, VARYING, invoke
from mlflc import plots
from mlflc.cli import app
from mlflc.config import load_config
from plot_helpers import make_run, make_sweep

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

EXE = Path(sys.executable).with_name("mlflc")
COMMANDS = sorted(typer.main.get_command(app).commands)
FIG09_POLES = "-0.1794,-6+5j,-6-5j,6+5j,6-5j"
#: A terminal wide enough that help text is not wrapped (typer's rich help reads TERMINAL_WIDTH at import).
WIDE = {"TERMINAL_WIDTH": "400"}
#: Examples left out of test_examples_run_from_the_repository_root: a minute or more each
#: (the 1,448-design grid, 1,200-member ensembles, the whole paper); their paths are checked.
SLOW_EXAMPLES = {"sweep-poles", "stability", "reproduce"}


def mlflc_process(*args, env=None, **options):
    """The installed console script (its real ``main()``), output captured as text."""
    return subprocess.run([str(EXE), *map(str, args)], capture_output=True, text=True, env=env, **options)


def help_output(*args) -> str:
    """``mlflc ARGS`` in this process, its help on stdout."""
    result = CliRunner().invoke(app, [str(a) for a in args], prog_name="mlflc")
    assert result.exit_code == 0, result.output
    return result.stdout


def flat(text: str) -> str:
    """Help output as one line of words: panel borders and line breaks (rich wraps at spaces) removed."""
    return re.sub(r"\s+", " ", re.sub(r"[│╭╮╰╯─]", " ", text))


def documented_texts(name: str) -> list[str]:
    """The help texts of a command as written: its docstring, epilog, and each parameter's help."""
    command = typer.main.get_command(app).commands[name]
    return [command.help or "", command.epilog or ""] + [getattr(p, "help", None) or "" for p in command.params]


def examples(name: str) -> list[str]:
    """The example command lines of a command's epilog: paragraphs that start with ``mlflc``."""
    epilog = typer.main.get_command(app).commands[name].epilog or ""
    return [p.strip() for p in re.split(r"\n\s*\n", epilog) if p.strip().startswith("mlflc ")]


# ----------------------------------------------------------------------------- version, help, completion


def test_version_prints_mlflc_and_the_version_on_stdout():
    result = invoke("--version")
    assert result.exit_code == 0 and result.stdout == f"mlflc {mlflc.__version__}\n" and result.stderr == ""
    proc = mlflc_process("--version")
    assert proc.returncode == 0 and proc.stdout == f"mlflc {mlflc.__version__}\n"


def test_bare_mlflc_prints_the_help_and_exits_0():
    proc = mlflc_process(env={**os.environ, **WIDE})
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert "Usage: mlflc [OPTIONS] COMMAND" in proc.stdout
    assert all(name in proc.stdout for name in COMMANDS)
    assert proc.stdout == mlflc_process("--help", env={**os.environ, **WIDE}).stdout


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_dash_h_is_help_for_the_app_and_every_command(command):
    args = [command] if command else []
    short = help_output(*args, "-h")
    assert short == help_output(*args, "--help")
    assert f"Usage: mlflc {command}".rstrip() in short and "-h" in short


def test_shell_completion_is_installed_and_shown():
    listed = help_output("--help")
    assert "--install-completion" in listed and "--show-completion" in listed
    # Typer detects the shell it runs in (its parent process); from bash it prints bash's script.
    # The second command (passing the exit code on) keeps bash from exec'ing mlflc in its place,
    # which would leave the detection to whatever started the tests (no shell under a detached job).
    proc = subprocess.run(
        ["bash", "-c", f"{shlex.quote(str(EXE))} --show-completion; exit $?"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert "_MLFLC_COMPLETE" in proc.stdout and "complete -o default -F _mlflc_completion mlflc" in proc.stdout
    # Named explicitly (typer's switch for shells it cannot detect), zsh gets its own script.
    zsh = mlflc_process(
        "--show-completion", "zsh", env={**os.environ, "_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION": "1"}
    )
    assert zsh.returncode == 0 and zsh.stdout.startswith("#compdef mlflc")


def test_kind_completes_the_plot_kinds():
    env = {**os.environ, "_MLFLC_COMPLETE": "complete_bash", "COMP_WORDS": "mlflc plot RUN --kind ", "COMP_CWORD": "4"}
    listed = mlflc_process(env=env)
    assert listed.returncode == 0 and listed.stdout.split() == list(plots.KINDS), listed.stderr
    started = mlflc_process(env={**env, "COMP_WORDS": "mlflc plot RUN --kind st"})
    assert started.stdout.split() == ["stick", "stability", "steps"]


# ----------------------------------------------------------------------------- help texts


#: How typer's help names a value's Python type where no metavar is given.
TYPE_PLACEHOLDER = re.compile(r"<(?:list\[\w+\]|bool|int|float|str|text|path|file|dir|\w+ range)>")


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_help_names_values_by_their_metavars_not_python_types(command):
    shown = mlflc_process(*([command] if command else []), "--help", env={**os.environ, **WIDE}).stdout
    assert TYPE_PLACEHOLDER.findall(shown) == []


@pytest.mark.parametrize("command", COMMANDS)
def test_help_paragraphs_are_not_broken_mid_sentence(command):
    """On a terminal wide enough, every paragraph of the docstring and of the epilog is one line
    (but for an example's shell continuations)."""
    click_command = typer.main.get_command(app).commands[command]
    shown = [line.strip() for line in mlflc_process(command, "--help", env={**os.environ, **WIDE}).stdout.splitlines()]
    for text in (click_command.help, click_command.epilog):
        for paragraph in re.split(r"\n\s*\n", text or ""):
            for piece in re.split(r"\\\n", paragraph.strip()):
                one_line = " ".join(piece.split()).replace("\\[", "[")
                assert any(one_line in line for line in shown), one_line


def test_the_guide_names_the_system_packages_that_ci_installs_and_make_test_does_not():
    packages = re.findall(r"packages\+=\((\S+)\)", (ROOT / ".ci" / "run").read_text(encoding="utf-8"))
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    development = (ROOT / "docs" / "guide" / "development.md").read_text(encoding="utf-8")
    assert packages and "apt-get" not in makefile
    assert [p for p in packages if f"`{p}`" not in development] == []
    assert "`make test` installs no system package" in flat(development)


def test_every_plot_kind_is_in_plot_help_and_in_the_guide():
    command = typer.main.get_command(app).commands["plot"]
    kind_help = next(p.help for p in command.params if "--kind" in p.opts)
    assert [kind for kind in plots.KINDS if not re.search(rf"\b{kind}\b", kind_help)] == []
    assert flat(kind_help) in flat(help_output("plot", "--help"))
    section = (ROOT / "docs" / "guide" / "plotting.md").read_text(encoding="utf-8")
    assert re.findall(r"^\| `(\w+)` \|", section, re.MULTILINE) == list(plots.KINDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_an_example_whose_files_exist(command):
    lines = examples(command)
    assert lines, f"mlflc {command} --help has no example"
    assert all(line.startswith(f"mlflc {command} ") for line in lines)
    shown = flat(help_output(command, "--help"))
    for line in lines:
        assert flat(line) in shown
        for path in re.findall(r"configs/[\w./-]+", line):
            assert (ROOT / path).exists(), path


@pytest.mark.parametrize("command", sorted(set(COMMANDS) - SLOW_EXAMPLES))
def test_examples_run_from_the_repository_root(command, tmp_path):
    """Each example, run by bash as printed, in a folder that has the repository's configs/."""
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    env = {**os.environ, "PATH": f"{EXE.parent}{os.pathsep}{os.environ['PATH']}", "MPLBACKEND": "Agg"}
    for line in examples(command):
        proc = subprocess.run(["bash", "-c", line], capture_output=True, text=True, cwd=tmp_path, env=env)
        assert proc.returncode == 0, f"{line}\n{proc.stderr}"
        assert proc.stdout.strip(), line


@pytest.mark.parametrize("command", COMMANDS)
def test_help_shows_its_bracketed_text_literally(command):
    """Typer renders help as rich markup, where [i] would be a style: it must show as written."""
    shown = flat(help_output(command, "--help"))
    written = "\n".join(documented_texts(command))
    for bracketed in re.findall(r"\\?\[[^\]\n]*\]", written):
        assert bracketed.replace("\\[", "[") in shown, bracketed
    if command == "sweep-poles":
        assert "NAME[i] for one joint" in shown


def option(command: str, name: str):
    """The click parameter ``name`` (its Python name) of ``mlflc COMMAND``."""
    return next(p for p in typer.main.get_command(app).commands[command].params if p.name == name)


def test_cli_defaults_are_those_of_the_library():
    """Each CLI default is the library's own, as the option's default or as the value its help text
    names (the stability options read them from mlflc.stability.defaults, which the library uses too)."""
    from mlflc.reproduce.claims import ClaimsFile
    from mlflc.results import SERIES_COMPRESSION
    from mlflc.stability import BasinOptions, PushOptions, StabilityOptions
    from mlflc.stability.defaults import BASIN_ANGLE_RANGE, BASIN_COUNT, BASIN_RATE_RANGE

    stability = StabilityOptions()
    fields = {"load_tol": "load_tolerance"}
    for name in ("members", "fd_scale", "fit_scale", "decay_steps", "survive_steps", "repeats", "load_tol", "seed"):
        assert option("stability", name).default == getattr(stability, fields.get(name, name)), name
    push = PushOptions()
    named = {
        "push_step": f"(default {push.step})",
        "push_phase": f"({push.phase:g})",
        "push_duration": f"({push.duration:g})",
        "push_tol": f"({push.tolerance:g})",
        "basin_steps": f"({BasinOptions.__dataclass_fields__['steps'].default})",
        "basin_range": f"(default ±{BASIN_ANGLE_RANGE[1]:g} deg, ±{BASIN_RATE_RANGE[1]:g} deg/s, {BASIN_COUNT} each)",
    }
    for name, text in named.items():
        assert option("stability", name).default is None and text in option("stability", name).help, name
    assert BASIN_ANGLE_RANGE[0] == -BASIN_ANGLE_RANGE[1] and BASIN_RATE_RANGE[0] == -BASIN_RATE_RANGE[1]

    render = inspect.signature(plots.render).parameters
    for name in ("fmt", "dpi", "stick_interval", "video"):
        assert option("plot", name).default == render[name].default, name

    assert option("run", "compress").default == SERIES_COMPRESSION

    members = ClaimsFile.model_fields["members"].default
    assert f"(default: the file's, {members})" in option("reproduce", "members").help


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_help_has_no_ticket_references(command):
    shown = help_output(*([command] if command else []), "--help")
    assert not re.search(r"#\d+|\b(issue|ticket|todo|fixme|jira)\b|\bgh-\d+", shown, re.IGNORECASE), shown


# ----------------------------------------------------------------------------- streams


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return make_run(tmp_path_factory.mktemp("runs"), FIG09, "simulation.duration=1.2", "expect=[]")


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    grid = {"grid": {"poles.real": [-1.0, -0.5], "poles.pairs[0].re": [-6.0, -5.0]}}
    return make_sweep(tmp_path_factory.mktemp("sweep"), "streams", grid)


@pytest.fixture(scope="module")
def sweep_spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "tiny.yaml"
    spec = {"name": "tiny", "base": str(FIG09), "overrides": {"simulation.duration": 0.2}}
    path.write_text(yaml.safe_dump(spec | {"grid": {"poles.real": [-1.0, -0.5]}}))
    return path


#: Per command: its arguments (a function of a fresh output folder and the fixtures), what
#: stdout holds without --json ("paths" written, a "table" with this header, or nothing), and
#: what --verbose adds on stderr.
CASES = {
    "run": (
        lambda out, fx: ["run", FIG09, "simulation.duration=0.3", "expect=[]", "--out", out],
        "paths",
        "config_sha256",
    ),
    "validate": (lambda out, fx: ["validate", FIG09, VARYING], None, "config_sha256"),
    "check": (lambda out, fx: ["check", fx["run_dir"]], "condition holds", "check: "),
    "design": (lambda out, fx: ["design", "--poles", FIG09_POLES, "--config", FIG09], "characteristic", "design: "),
    "export": (lambda out, fx: ["export", "--poles", FIG09_POLES, "--out", out], "paths", "export: the controller"),
    "plot": (lambda out, fx: ["plot", fx["run_dir"], "--kind", "steps", "--dpi", 40, "--out", out], "paths", "plot: "),
    "sweep-poles": (
        lambda out, fx: ["sweep-poles", fx["sweep_spec"], "--workers", 1, "--out", out],
        "paths",
        "sweep-poles: ",
    ),
    "sweep-poles --top": (lambda out, fx: ["sweep-poles", "--top", 3, fx["sweep_file"]], "rank", None),
    "stability": (
        lambda out, fx: ["stability", FIG09, "--members", 24, "--decay-steps", 2, "--workers", 1, "--out", out],
        "paths",
        f"stability: {FIG09} -> fig09_small_error",
    ),
    "reproduce": (
        lambda out, fx: [
            "reproduce",
            PAPER / "claims.yaml",
            "--only",
            "eq29-coefficients",
            "--workers",
            1,
            "--out",
            out,
        ],
        "paths",
        "reproduce: ",
    ),
}


def json_lines(text: str) -> list[str]:
    """Lines of ``text`` that parse as a JSON object or list."""
    found = []
    for line in text.splitlines():
        try:
            if isinstance(json.loads(line), dict | list):
                found.append(line)
        except ValueError:
            continue
    return found


@pytest.mark.parametrize("case", sorted(CASES))
def test_data_on_stdout_messages_on_stderr(case, tmp_path, run_dir, sweep_file, sweep_spec):
    arguments, stdout_holds, verbose_marker = CASES[case]
    fixtures = {"run_dir": run_dir, "sweep_file": sweep_file, "sweep_spec": sweep_spec}
    folders = iter(tmp_path / name for name in ("json", "normal", "quiet", "verbose"))

    as_json = invoke(*arguments(next(folders), fixtures), "--json")
    assert as_json.exit_code == 0, as_json.output
    json.loads(as_json.stdout)  # one JSON document, nothing else
    assert json_lines(as_json.stderr) == [] and as_json.stderr.strip() != as_json.stdout.strip()

    normal = invoke(*arguments(next(folders), fixtures))
    assert normal.exit_code == 0, normal.output
    assert json_lines(normal.stdout) == []
    if stdout_holds == "paths":
        lines = normal.stdout.splitlines()
        assert lines and all(Path(line).exists() for line in lines), normal.stdout
    elif stdout_holds is None:
        assert normal.stdout == ""
    else:
        assert stdout_holds in normal.stdout
    assert "warning" not in normal.stdout

    quiet = invoke("--quiet", *arguments(next(folders), fixtures))
    assert quiet.exit_code == 0 and quiet.stderr == "", quiet.stderr
    assert len(quiet.stdout.splitlines()) == len(normal.stdout.splitlines())

    if verbose_marker is not None:
        verbose = invoke("--verbose", *arguments(next(folders), fixtures))
        assert verbose.exit_code == 0, verbose.output
        assert verbose_marker in verbose.stderr and verbose_marker not in normal.stderr
        assert verbose.stdout.count("\n") == normal.stdout.count("\n")


def test_human_messages_go_to_stderr_and_quiet_keeps_the_errors(tmp_path):
    design = invoke("design", "--poles", FIG09_POLES)
    assert "warning: right-half-plane poles" in design.stderr and "warning" not in design.stdout
    assert "S3" in design.stdout
    assert "warning" not in invoke("-q", "design", "--poles", FIG09_POLES).stderr
    ok = invoke("validate", FIG09)
    assert ok.stdout == "" and ok.stderr == f"ok: {FIG09}\n"
    bad = tmp_path / "bad.yaml"
    bad.write_text("simulation: {duration: 0}\n")
    for command in ("run", "validate"):
        result = invoke("-q", command, bad, *(["--out", tmp_path / "runs"] if command == "run" else []))
        assert result.exit_code == 2 and result.stderr == f"{bad}: simulation.duration: must be > 0\n"
        assert result.stdout == ""
    both = invoke("--quiet", "--verbose", "validate", FIG09)
    assert both.exit_code == 2 and "not both" in both.stderr


def test_the_global_options_may_follow_the_command(tmp_path):
    quiet = invoke("run", "-q", FIG09, "simulation.duration=0.05", "expect=[]", "--out", tmp_path / "runs")
    assert quiet.exit_code == 0 and quiet.stderr == "" and quiet.stdout.strip(), quiet.output
    assert invoke("design", "--poles", FIG09_POLES, "--quiet").stderr == ""
    verbose = invoke("validate", FIG09, "--verbose")
    assert verbose.exit_code == 0 and "config_sha256" in verbose.stderr
    both = invoke("-q", "validate", FIG09, "-v")
    assert both.exit_code == 2 and "not both" in both.stderr
    # After --, a -q is a file like any other argument there.
    assert invoke("validate", FIG09, "--", "-q").stderr.endswith("-q: no such file\n")


def test_validate_json_reports_each_file(tmp_path):
    folder = tmp_path / "batch"
    folder.mkdir()
    (folder / "a_good.yaml").write_text("name: walk\nsimulation: {duration: 0.5}\n")
    (folder / "b_bad.yaml").write_text("controller: {gains: [1, 2]}\n")
    result = invoke("validate", folder, "--json")
    assert result.exit_code == 2
    reports = json.loads(result.stdout)
    plain_error = invoke("validate", folder / "b_bad.yaml").stderr.strip()
    assert reports == [
        {"file": str(folder / "a_good.yaml"), "name": "walk", "valid": True, "error": None},
        {"file": str(folder / "b_bad.yaml"), "name": None, "valid": False, "error": plain_error},
    ]
    assert "controller.gains: must have 3 items" in plain_error
    single = invoke("validate", FIG09, "--json")
    assert single.exit_code == 0
    assert json.loads(single.stdout) == {
        "file": str(FIG09),
        "name": load_config(FIG09).name,
        "valid": True,
        "error": None,
    }
    several = json.loads(invoke("validate", PAPER, "--json").stdout)
    assert [r["file"] for r in several] == [str(p) for p in sorted(PAPER.glob("*.yaml")) if p.name != "claims.yaml"]
    assert all(r["valid"] for r in several)


# ----------------------------------------------------------------------------- tables


def test_tables_are_plain_text_in_a_pipe_with_the_numbers_of_the_json(sweep_file):
    """Through a pipe: no colour codes, one line per row, the values --json gives."""
    env = {key: value for key, value in os.environ.items() if key not in ("FORCE_COLOR", "COLUMNS")}
    rows = json.loads(mlflc_process("sweep-poles", "--top", 4, "--by", "rms_error_deg[0]", sweep_file, "--json").stdout)
    proc = mlflc_process("sweep-poles", "--top", 4, "--by", "rms_error_deg[0]", sweep_file, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "\x1b[" not in proc.stdout
    header, rule, *body = proc.stdout.splitlines()
    assert header.split()[:3] == ["rank", "row", "name"] and header.endswith("rms_error_deg[0] (stance)")
    assert set(rule) == {"─"} and len(body) == len(rows) == 4
    for line, row in zip(body, rows):
        cells = line.split()
        assert [cells[0], cells[1], cells[-1]] == [str(row["rank"]), str(row["row"]), f"{row['value']:.6g}"]
        assert row["poles"] in line


def test_tables_have_colour_on_a_terminal(sweep_file):
    pty = pytest.importorskip("pty")
    leader, follower = pty.openpty()
    env = {key: value for key, value in os.environ.items() if key not in ("NO_COLOR", "COLUMNS")}
    try:
        proc = subprocess.run(
            [str(EXE), "sweep-poles", "--top", "2", str(sweep_file)],
            stdout=follower,
            stderr=subprocess.PIPE,
            env={**env, "TERM": "xterm-256color"},
        )
        os.close(follower)
        follower = -1
        chunks = []
        while True:
            try:
                chunk = os.read(leader, 65536)
            except OSError:  # the terminal's other end is closed: all is read
                break
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(leader)
        if follower != -1:
            os.close(follower)
    assert proc.returncode == 0, proc.stderr
    assert b"\x1b[" in b"".join(chunks) and b"rank" in b"".join(chunks)


def test_batch_summary_is_one_line_per_experiment_on_stderr(tmp_path):
    batch = tmp_path / "batch"
    batch.mkdir()
    names = ["a_long_experiment_name_for_the_table", "b"]
    for name in names:
        (batch / f"{name}.yaml").write_text("simulation: {duration: 0.05}\n")
    proc = mlflc_process("run", batch, "--out", tmp_path / "runs")
    assert proc.returncode == 0, proc.stderr
    run_dirs = proc.stdout.splitlines()
    assert [Path(d).name.split("-")[0] for d in run_dirs] == names and all(Path(d).is_dir() for d in run_dirs)
    header, _, *rows = proc.stderr.splitlines()
    assert header.split()[:3] == ["experiment", "status", "PI"]
    assert [row.split()[0] for row in rows] == names
    assert [row.split()[-1] for row in rows] == run_dirs
