"""``mlflc export``: the node files evaluated by the real fuzzylite engine, the cascade description
re-evaluated against the MLFLC, and every bad input refused without writing anything.

The reference for one node is :func:`mlflc.fuzzy.fsc` (Fig. 3, E10); the reference for the
cascade is :func:`mlflc.fuzzy.mlflc` (Figs. 4–5). fuzzylite reads both the ``.fll`` and the
``.fis`` file (``fuzzylite -i FILE -if FORMAT -of fld -d INPUTS``).
"""

import json
import shutil
import subprocess

import numpy as np
import pytest

from conftest import FIG09, invoke
from mlflc import design, fuzzy
from mlflc.config import load_config

pytestmark = pytest.mark.end_to_end  # simulates whole walks or starts processes

FUZZYLITE = shutil.which("fuzzylite")
needs_fuzzylite = pytest.mark.skipif(
    FUZZYLITE is None, reason="the fuzzylite command-line tool is not installed (apt-get install -y fuzzylite)"
)
FIG09_POLES = "-0.1794,-6+5j,-6-5j,6+5j,6-5j"
#: Node settings checked: the paper's seven linear labels, and two others with uneven levels.
NODE_SETTINGS = [
    (7, None),
    (5, [-1.0, -0.6, 0.05, 0.3, 1.0]),
    (9, [-0.9, -0.8, -0.5, -0.4, 0.0, 0.1, 0.5, 0.85, 0.95]),
]


def fuzzylite_outputs(node_file, fmt, e, ec, work_dir):
    """Evaluate a node file with the fuzzylite command-line tool on input pairs (e, ec)."""
    inputs = work_dir / f"inputs_{node_file.stem}_{fmt}.fld"
    outputs = work_dir / f"outputs_{node_file.stem}_{fmt}.fld"
    inputs.write_text("E_e E_c\n" + "".join(f"{float(a)!r} {float(b)!r}\n" for a, b in zip(e, ec)))
    command = [FUZZYLITE, "-i", node_file, "-if", fmt, "-of", "fld", "-d", inputs, "-o", outputs]
    command += ["-decimals", "17", "-dheader", "false", "-dinputs", "false"]
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    # fuzzylite exits 0 even when it cannot import a file; it then prints the error.
    assert "error" not in (done.stdout + done.stderr).lower(), done.stdout + done.stderr
    values = np.loadtxt(outputs, ndmin=1)
    assert values.shape == (len(e),)
    return values


def input_grid(labels, seed=0):
    """Inputs on the centres, inside the cells, at ±1 and far beyond.

    fuzzylite compares with a tolerance of 1e-6 (mlflc.export's docstring), so points inside
    a cell keep a grade of at least 0.01 in both sets (rule strengths ≥ 1e-4): the grid then
    checks the export, not that tolerance.
    """
    h = (labels - 1) // 2
    centres = np.arange(-h, h + 1) / h
    fractions = np.array([0.01, 0.137, 0.25, 0.5, 0.6180339887, 0.8, 0.99])
    inside = (centres[:-1, None] + fractions[None, :] / h).ravel()
    rng = np.random.default_rng(seed)
    random = rng.uniform(-1, 1, 40)
    cell_fraction = (random + 1) * h % 1
    random = random[(cell_fraction > 0.01) & (cell_fraction < 0.99)]
    beyond = [-1e300, -37.5, -3.0, -1.5, -1 - 1e-7, 1 + 1e-7, 1.25, 2.0, 50.0, 1e300]
    values = np.concatenate([centres, inside, random, beyond])
    e, ec = np.meshgrid(values, values)
    return e.ravel(), ec.ravel()


def export_node(tmp_path, labels, levels):
    """The node files of ``mlflc export --poles ... --labels N [--levels ...]``; their folder."""
    out = tmp_path / f"node_{labels}"
    args = ["export", "--poles", FIG09_POLES, "--labels", labels, "--out", out, "--json"]
    if levels is not None:
        args += ["--levels", ",".join(repr(v) for v in levels)]
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == [str(out / name) for name in ("fsc.fll", "fsc.fis", "cascade.json")]
    return out


@needs_fuzzylite
@pytest.mark.parametrize(("labels", "levels"), NODE_SETTINGS)
@pytest.mark.parametrize("fmt", ["fll", "fis"])
def test_fuzzylite_evaluates_the_node_like_the_fsc(tmp_path, labels, levels, fmt):
    out = export_node(tmp_path, labels, levels)
    e, ec = input_grid(labels)
    got = fuzzylite_outputs(out / f"fsc.{fmt}", fmt, e, ec, tmp_path)
    want = fuzzy.fsc(e, ec, labels, levels)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # Every level of the rule table is reached (the grid holds every pair of centres), and an
    # input beyond ±1 gives the output at ±1.
    for level in np.unique(fuzzy.rule_table(fuzzy.output_levels(labels, levels))):
        assert np.any(np.abs(got - level) < 1e-12), level
    beyond = (np.abs(e) > 1) | (np.abs(ec) > 1)
    at_the_edge = fuzzy.fsc(np.clip(e[beyond], -1, 1), np.clip(ec[beyond], -1, 1), labels, levels)
    np.testing.assert_allclose(got[beyond], at_the_edge, rtol=0, atol=1e-9)


def evaluate_cascade(description, errors, node):
    """u_l = −G_l,u Γ_l(x) for every l, walking the layers of ``cascade.json`` with ``node(e, ec)``.

    Returns the controls, shape (n, 3), and the inputs (E_e, E_c) of every FSC, shape (n, 15, 2).
    """
    inputs = [f"s{j}" for j in range(1, len(description["errors"]) + 1)]
    control, node_inputs = [], []
    for controller in description["controllers"]:
        signals = dict(zip(inputs, (errors * np.asarray(controller["scaling_factors"])).T))
        for layer in description["layers"]:
            nodes = layer["nodes"]
            e = np.concatenate([signals[node_spec["inputs"][0]] for node_spec in nodes])
            ec = np.concatenate([signals[node_spec["inputs"][1]] for node_spec in nodes])
            node_inputs += [np.stack([signals[name] for name in node_spec["inputs"]], axis=-1) for node_spec in nodes]
            for node_spec, value in zip(nodes, np.split(node(e, ec), len(nodes))):
                signals[node_spec["output"]] = value
        control.append(-controller["gain"] * signals[description["output"]])
    return np.stack(control, axis=-1), np.stack(node_inputs, axis=1)


def weakest_rule(e, ec, labels):
    """The smallest non-zero strength of a rule that (e, ec) fires (product of grades, Fig. 3)."""

    def weakest_grade(values):
        cell_fraction = (np.clip(values, -1, 1) + 1) * ((labels - 1) // 2) % 1
        return np.where(cell_fraction == 0, 1.0, np.minimum(cell_fraction, 1 - cell_fraction))

    return weakest_grade(e) * weakest_grade(ec)


def random_errors(n, seed=1, decades=(-4, 0)):
    """Errors x = Y − Y_d, normal with a scale spread over ``decades`` of ten (rad, rad/s):
    scaled inputs from well inside the universe to far beyond it."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 6)) * 10.0 ** rng.uniform(*decades, size=(n, 1))


@pytest.fixture
def fig09_export(tmp_path):
    result = invoke("export", FIG09, "--out", tmp_path / "fig09", "--json")
    assert result.exit_code == 0, result.output
    return tmp_path / "fig09", json.loads((tmp_path / "fig09" / "cascade.json").read_text())


def test_the_cascade_json_describes_fig4_and_the_design(fig09_export):
    _, description = fig09_export
    experiment = load_config(FIG09)
    poles = design.PAPER_DESIGNS["fig09_small_error"]
    assert description["errors"] == ["theta1", "theta1_rate", "theta2", "theta2_rate", "theta3", "theta3_rate"]
    # Fig. 4 for six inputs: three FSCs, then two with the odd one passed on, then one.
    pairing = [[node["inputs"] for node in layer["nodes"]] for layer in description["layers"]]
    assert pairing == [[["s1", "s2"], ["s3", "s4"], ["s5", "s6"]], [["y1_1", "y1_2"]], [["y2_1", "y1_3"]]]
    assert [layer["passed"] for layer in description["layers"]] == [[], ["y1_3"], []]
    assert description["output"] == "y3_1"
    assert all(
        node["files"] == {"fll": "fsc.fll", "fis": "fsc.fis"}
        for layer in description["layers"]
        for node in layer["nodes"]
    )
    np.testing.assert_array_equal(description["scaling_factors"], design.scaling_factors(poles, 62.8))
    assert [c["scaling_factors"] for c in description["controllers"]] == description["scaling_factors"]
    assert description["gains"] == [1500.0, 1000.0, 1500.0] == experiment.controller.gains
    assert [design.parse_pole(p) for p in description["poles"]] == list(poles)
    assert description["normalization"] == 62.8
    assert description["fsc"]["labels"] == 7
    assert description["fsc"]["output_levels"] == fuzzy.output_levels(7).tolist()


def test_the_cascade_json_with_the_fsc_gives_the_mlflc(fig09_export):
    _, description = fig09_export
    errors = random_errors(500)
    levels = description["fsc"]["output_levels"]
    got, _ = evaluate_cascade(description, errors, lambda e, ec: fuzzy.fsc(e, ec, 7, levels))
    controller = load_config(FIG09).controller
    want, _ = fuzzy.mlflc(errors, controller.design_matrix(), controller.gains)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * max(controller.gains))
    # Both saturated and unsaturated outputs are exercised.
    gamma = np.abs(want) / np.asarray(controller.gains)
    assert (gamma > 1 - 1e-12).any() and (gamma < 0.5).any()


@needs_fuzzylite
@pytest.mark.parametrize("fmt", ["fll", "fis"])
def test_the_cascade_json_with_fuzzylite_gives_the_mlflc(fig09_export, tmp_path, fmt):
    """Γ_l node by node in fuzzylite.

    fuzzylite drops a rule of strength ≤ 1e-6 (mlflc.export's docstring); samples where some
    FSC fires a rule weaker than 1e-5 are left out (ten times that tolerance); most remain.
    """
    out, description = fig09_export
    errors = random_errors(400, seed=2, decades=(-1, 1))
    node_file = out / description["fsc"]["files"][fmt]
    got, _ = evaluate_cascade(description, errors, lambda e, ec: fuzzylite_outputs(node_file, fmt, e, ec, tmp_path))
    levels = description["fsc"]["output_levels"]
    _, node_inputs = evaluate_cascade(description, errors, lambda e, ec: fuzzy.fsc(e, ec, 7, levels))
    clear = (weakest_rule(node_inputs[..., 0], node_inputs[..., 1], 7) >= 1e-5).all(axis=1)
    assert clear.sum() >= len(errors) / 2
    controller = load_config(FIG09).controller
    want, _ = fuzzy.mlflc(errors[clear], controller.design_matrix(), controller.gains)
    np.testing.assert_allclose(got[clear], want, rtol=0, atol=1e-9 * max(controller.gains))


def test_a_config_with_explicit_factors_and_levels_is_exported_as_is(tmp_path):
    matrix = np.arange(18, dtype=float).reshape(3, 6) / 20 - 0.4
    levels = [-1.0, -0.2, 0.0, 0.5, 0.7]
    out = tmp_path / "explicit"
    result = invoke(
        "export",
        FIG09,
        "controller.poles=null",
        f"controller.scaling_factors={matrix.tolist()}",
        "controller.labels=5",
        f"controller.output_levels={levels}",
        "controller.gains=[10, 20, 30]",
        "--format",
        "fll",
        "--out",
        out,
        "--json",
    )
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == [str(out / "fsc.fll"), str(out / "cascade.json")]
    assert sorted(p.name for p in out.iterdir()) == ["cascade.json", "fsc.fll"]
    description = json.loads((out / "cascade.json").read_text())
    assert description["poles"] is None and description["normalization"] is None
    assert description["fsc"]["files"] == {"fll": "fsc.fll"}
    errors = random_errors(300, seed=3)
    got, _ = evaluate_cascade(description, errors, lambda e, ec: fuzzy.fsc(e, ec, 5, levels))
    want, _ = fuzzy.mlflc(errors, matrix, [10, 20, 30], 5, levels)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * 30)


def test_existing_files_are_kept_unless_forced(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "fsc.fis").write_text("my own system\n")
    result = invoke("export", "--poles", FIG09_POLES, "--out", out)
    assert result.exit_code == 2
    assert result.stderr.strip() == f"export: {out / 'fsc.fis'}: exists (use --force to replace it)"
    assert sorted(p.name for p in out.iterdir()) == ["fsc.fis"]
    assert (out / "fsc.fis").read_text() == "my own system\n"
    forced = invoke("export", "--poles", FIG09_POLES, "--out", out, "--force")
    assert forced.exit_code == 0, forced.output
    assert sorted(p.name for p in out.iterdir()) == ["cascade.json", "fsc.fis", "fsc.fll"]
    assert (out / "fsc.fis").read_text().startswith("[System]\nName='fsc'\nType='sugeno'")


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--poles", "-1,-6+5j,-6-5j,6+5j"], "poles: five poles are needed"),
        (["--poles", "-1,-6+5j,-6-4j,6+5j,6-5j"], "has no conjugate"),
        (["--poles", "-1,oops,-6-5j,6+5j,6-5j"], "export: --poles: cannot read 'oops'"),
        (["--poles", FIG09_POLES, "--normalization", "0"], "normalization: must be a non-zero number"),
        (["--poles", FIG09_POLES, "--gains", "1,2"], "gains: must have 3 items, got 2"),
        (["--poles", FIG09_POLES, "--gains", "1,x,3"], "export: --gains: expected comma-separated numbers"),
        (["--poles", FIG09_POLES, "--labels", "6"], "labels: must be odd"),
        (["--poles", FIG09_POLES, "--levels", "0,1"], "output_levels must have 7 values"),
        (["--poles", FIG09_POLES, "--format", "xml"], "export: --format: expected one of fll, fis, both, got 'xml'"),
        (["--poles", FIG09_POLES, str(FIG09)], "give either CONFIG"),
        ([str(FIG09), "--gains", "1,2,3"], "export: --gains goes with --poles"),
        (["missing.yaml"], "missing.yaml: no such file"),
        ([str(FIG09), "controller.labels=4"], "controller.labels: must be odd"),
        ([], "export: give an experiment file (CONFIG) or --poles"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, args, expected):
    out = tmp_path / "never"
    result = invoke("export", *args, "--out", out)
    assert result.exit_code == 2, result.output
    assert expected in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "Traceback" not in result.output and result.stdout == ""
    assert not out.exists()


def test_out_must_be_a_folder(tmp_path):
    target = tmp_path / "a_file"
    target.write_text("keep\n")
    result = invoke("export", "--poles", FIG09_POLES, "--out", target)
    assert result.exit_code == 2 and "is not a folder" in result.stderr
    assert target.read_text() == "keep\n"


def test_no_partial_files_are_left(fig09_export):
    out, _ = fig09_export
    assert sorted(p.name for p in out.iterdir()) == ["cascade.json", "fsc.fis", "fsc.fll"]
