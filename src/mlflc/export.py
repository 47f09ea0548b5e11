"""Exporting the MLFLC to fuzzy-logic tools: FSC node files and a description of the cascade.

One Fuzzy Suction Controller (Fig. 3, E10) is written as a fuzzylite engine (``.fll``) and
as a MATLAB Fuzzy Logic Toolbox system (``.fis``, Sugeno type). Every FSC of the controller
is the same node: Γ_l differ only in the scaling factors G_l,j applied to their inputs
*before* the first layer and in the gain G_l,u applied *after* the last (Fig. 4, Eq. 16),
and all three Γ_l use the same labels and output levels. So one node file per format is
shared by all fifteen FSCs (three Γ_l of five FSCs each), and ``cascade.json`` says how they
are wired: the layers and pairing of Fig. 4, which node file each FSC uses, the 3 × 6
scaling factors over the errors x = Y − Y_d, the gains G_l,u and the sign u_l = −G_l,u Γ_l.

The node reproduces :func:`mlflc.fuzzy.fsc` exactly:

* inputs ``E_e`` and ``E_c`` on [−1, 1], N complement-type triangular sets with centres
  c_k = k/h, k = −h … h, h = (N − 1)/2; the two end sets are shoulders (trapezoids open
  to ±∞ in fll, to ±``DBL_MAX`` in fis, which reads no infinity) so that an input beyond
  ±1 has the grades of ±1, i.e. saturates; the fll inputs also lock their range;
* rule (i, j) fires the constant output U_clip(i+j) (:func:`mlflc.fuzzy.rule_table`);
* product t-norm (and its dual, the probabilistic sum, for "or", which no rule uses),
  product implication, weighted-average defuzzification (the centre average of Fig. 3);
  sum aggregation in fis, where MATLAB's Sugeno systems ask for it (fuzzylite's weighted
  average of constants does not aggregate, so the fll says ``none``).

fuzzylite compares numbers with a tolerance of 1e-6 (``fuzzylite::macheps``): a rule fires
only if its strength exceeds 1e-6, and an input within 1e-6 of a set's centre gets grade 1
in that set. Where a rule's strength is 1e-6 or less without being 0 (an input within about
1e-6 of a centre, or two small grades whose product is that small) fuzzylite's output is off
by the order of 1e-6 times the spread of the levels. In the paper's cascades this happens
often (some scaling factors are small, so some FSC inputs stay close to 0): for the Fig. 9
design on random errors Γ_l differed by up to 6e-7 (1e-3 N·m of u_l). Where every rule
that fires is stronger than that, on the centres and beyond ±1, fuzzylite agrees with
:func:`mlflc.fuzzy.fsc` to rounding (``tests/test_export.py``).

References
----------
K.-Y. Tu and T.-T. Lee, J. Chinese Inst. Eng. 27(1):55–68, 2004, Figs. 3–5, Eqs. (9)–(16).
"""

from __future__ import annotations

import json
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, design, fuzzy
from .schema import COORDINATES
from .storage import OutputLock, atomic_write

#: The node formats, by file suffix.
FORMATS = ("fll", "fis")
#: File stem of the shared FSC node and name of the cascade description.
NODE_STEM = "fsc"
CASCADE_FILE = "cascade.json"
#: Names of the node's variables in both formats (Eq. 9: E_e = G_1 x_1, E_c = G_2 x_2).
INPUT_NAMES = ("E_e", "E_c")
OUTPUT_NAME = "u"
#: Term prefixes: Ã_i on E_e, B̃_j on E_c, singleton outputs U_k (Fig. 3).
TERM_PREFIXES = ("A", "B")
OUTPUT_PREFIX = "U"
#: The outer foot of a shoulder in fis files: the largest finite double, so that every finite
#: input beyond ±1 has grade 1 (fuzzylite's fis reader does not read ``Inf``).
FIS_SHOULDER = sys.float_info.max


def float_text(value: float) -> str:
    """The shortest text that reads back as the same double (``repr``), for both formats.

    Parameters
    ----------
    value : float
        A number.

    Returns
    -------
    str
        ``repr(float(value))``.
    """
    return repr(float(value))


def term_name(prefix: str, label: int) -> str:
    """A valid fuzzylite/MATLAB name for label k ∈ {−h … h}: ``A_n3``, ``A_0``, ``A_p3``.

    Parameters
    ----------
    prefix : str
        The letter of an input's or the output's terms (:data:`TERM_PREFIXES`, :data:`OUTPUT_PREFIX`).
    label : int
        The label k, −h … h.

    Returns
    -------
    str
        ``<prefix>_0``, ``<prefix>_n<|k|>`` or ``<prefix>_p<k>``.
    """
    if label == 0:
        return f"{prefix}_0"
    return f"{prefix}_{'n' if label < 0 else 'p'}{abs(label)}"


def input_sets(labels: int):
    """The membership functions of one input: (label, kind, vertices) from −h to h.

    Interior sets are triangles (c − d, c, c + d) with d = 1/h; the ends are shoulders
    ``("left", (-1, -1 + d))`` and ``("right", (1 - d, 1))``: grade 1 beyond the centre.

    Parameters
    ----------
    labels : int
        Fuzzy sets per input N (odd, ≥ 3).

    Returns
    -------
    list of (int, str, tuple of float)
        Per set its label, ``triangle``, ``left`` or ``right`` and its vertices on [−1, 1].

    References
    ----------
    Tu & Lee (2004), Fig. 3 and Appendix B; docs/paper-notes.md E10.
    """
    fuzzy.output_levels(labels)  # validates labels (odd, ≥ 3)
    h = (labels - 1) // 2
    centres = [k / h for k in range(-h, h + 1)]
    sets: list[tuple[int, str, tuple[float, ...]]] = []
    for index, k in enumerate(range(-h, h + 1)):
        if index == 0:
            sets.append((k, "left", (centres[0], centres[1])))
        elif index == labels - 1:
            sets.append((k, "right", (centres[-2], centres[-1])))
        else:
            sets.append((k, "triangle", (centres[index - 1], centres[index], centres[index + 1])))
    return sets


def node_rules(labels: int):
    """The N² rules of Fig. 3 as (label i of E_e, label j of E_c, output label clip(i + j)).

    Parameters
    ----------
    labels : int
        Fuzzy sets per input N (odd).

    Returns
    -------
    list of (int, int, int)
        One rule per pair of labels, i of E_e outermost.

    References
    ----------
    Tu & Lee (2004), Fig. 3; docs/paper-notes.md E10.
    """
    h = (labels - 1) // 2
    return [(i, j, max(-h, min(h, i + j))) for i in range(-h, h + 1) for j in range(-h, h + 1)]


def _output_range(levels) -> tuple[float, float]:
    return min(-1.0, float(np.min(levels))), max(1.0, float(np.max(levels)))


def node_fll(labels: int = 7, levels=None) -> str:
    """One FSC as a fuzzylite engine (FuzzyLite Language, fuzzylite ≥ 6).

    Parameters
    ----------
    labels : int
        Fuzzy sets per input N (odd, ≥ 3).
    levels : sequence of float, optional
        Output levels U_−h … U_h (default linear, :func:`mlflc.fuzzy.output_levels`).

    Returns
    -------
    str
        The ``.fll`` text: inputs ``E_e``, ``E_c`` (range [−1, 1], locked), output ``u``
        (constant terms ``U_…``, weighted average), one rule block of N² rules (Fig. 3, E10).
    """
    lv = fuzzy.output_levels(labels, levels)
    lines = [
        f"# One Fuzzy Suction Controller (Tu & Lee 2004, Fig. 3), written by mlflc {__version__}.",
        "# Every FSC of the MLFLC cascade is this node; see cascade.json for the wiring.",
        f"Engine: {NODE_STEM}",
        f"  description: FSC with {labels} labels per input; rule (i, j) fires U_clip(i+j)",
    ]
    for name, prefix in zip(INPUT_NAMES, TERM_PREFIXES):
        lines += [
            f"InputVariable: {name}",
            "  description: normalized input, saturates at -1 and 1",
            "  enabled: true",
            "  range: -1.0 1.0",
            "  lock-range: true",
        ]
        for label, kind, v in input_sets(labels):
            if kind == "left":
                shape = f"Trapezoid -inf -inf {float_text(v[0])} {float_text(v[1])}"
            elif kind == "right":
                shape = f"Trapezoid {float_text(v[0])} {float_text(v[1])} inf inf"
            else:
                shape = "Triangle " + " ".join(float_text(x) for x in v)
            lines.append(f"  term: {term_name(prefix, label)} {shape}")
    low, high = _output_range(lv)
    lines += [
        f"OutputVariable: {OUTPUT_NAME}",
        "  description: normalized FSC output (centre average of the singleton levels)",
        "  enabled: true",
        f"  range: {float_text(low)} {float_text(high)}",
        "  lock-range: false",
        "  aggregation: none",
        "  defuzzifier: WeightedAverage TakagiSugeno",
        "  default: nan",
        "  lock-previous: false",
    ]
    h = (labels - 1) // 2
    lines += [f"  term: {term_name(OUTPUT_PREFIX, k)} Constant {float_text(lv[k + h])}" for k in range(-h, h + 1)]
    lines += [
        "RuleBlock: fig3",
        "  enabled: true",
        "  conjunction: AlgebraicProduct",
        "  disjunction: AlgebraicSum",
        "  implication: AlgebraicProduct",
        "  activation: General",
    ]
    a, b = INPUT_NAMES
    pa, pb = TERM_PREFIXES
    lines += [
        f"  rule: if {a} is {term_name(pa, i)} and {b} is {term_name(pb, j)} "
        f"then {OUTPUT_NAME} is {term_name(OUTPUT_PREFIX, k)}"
        for i, j, k in node_rules(labels)
    ]
    return "\n".join(lines) + "\n"


def node_fis(labels: int = 7, levels=None) -> str:
    """One FSC as a MATLAB Fuzzy Logic Toolbox system (``.fis``, Sugeno type).

    Parameters
    ----------
    labels, levels
        As for :func:`node_fll`.

    Returns
    -------
    str
        The ``.fis`` text: ``AndMethod='prod'``, ``OrMethod='probor'``, ``ImpMethod='prod'``,
        ``AggMethod='sum'``, ``DefuzzMethod='wtaver'``; ``trimf`` sets with ``trapmf``
        shoulders at the ends; ``constant`` output MFs; N² rules (Fig. 3, E10). MATLAB reads
        it with ``readfis``, fuzzylite with ``-if fis``.
    """
    lv = fuzzy.output_levels(labels, levels)
    rules = node_rules(labels)
    h = (labels - 1) // 2
    lines = [
        "[System]",
        f"Name='{NODE_STEM}'",
        "Type='sugeno'",
        "Version=2.0",
        "NumInputs=2",
        "NumOutputs=1",
        f"NumRules={len(rules)}",
        "AndMethod='prod'",
        "OrMethod='probor'",
        "ImpMethod='prod'",
        "AggMethod='sum'",
        "DefuzzMethod='wtaver'",
    ]
    for n, (name, prefix) in enumerate(zip(INPUT_NAMES, TERM_PREFIXES), start=1):
        lines += ["", f"[Input{n}]", f"Name='{name}'", "Range=[-1.0 1.0]", f"NumMFs={labels}"]
        for m, (label, kind, v) in enumerate(input_sets(labels), start=1):
            if kind == "left":
                kind_name, params = "trapmf", (-FIS_SHOULDER, -FIS_SHOULDER, v[0], v[1])
            elif kind == "right":
                kind_name, params = "trapmf", (v[0], v[1], FIS_SHOULDER, FIS_SHOULDER)
            else:
                kind_name, params = "trimf", v
            lines.append(
                f"MF{m}='{term_name(prefix, label)}':'{kind_name}',[{' '.join(float_text(p) for p in params)}]"
            )
    low, high = _output_range(lv)
    lines += [
        "",
        "[Output1]",
        f"Name='{OUTPUT_NAME}'",
        f"Range=[{float_text(low)} {float_text(high)}]",
        f"NumMFs={labels}",
    ]
    lines += [
        f"MF{k + h + 1}='{term_name(OUTPUT_PREFIX, k)}':'constant',[{float_text(lv[k + h])}]" for k in range(-h, h + 1)
    ]
    # Rule rows: MF index of E_e, of E_c, output MF index, (weight) : 1 for "and".
    lines += ["", "[Rules]"]
    lines += [f"{i + h + 1} {j + h + 1}, {k + h + 1} (1) : 1" for i, j, k in rules]
    return "\n".join(lines) + "\n"


NODE_WRITERS = {"fll": node_fll, "fis": node_fis}


def cascade_layers(inputs: int = 6):
    """The layers of Fig. 4 over ``inputs`` scaled inputs ``s1 … sn``, as data.

    Layer by layer, neighbours (s1, s2), (s3, s4), … go into one FSC each (first as E_e,
    second as E_c); an odd one passes unchanged to the next layer. Signals are named
    ``s<j>`` (scaled inputs) and ``y<layer>_<node>`` (FSC outputs).

    Parameters
    ----------
    inputs : int, optional
        Number n ≥ 1 of scaled inputs (6 for the biped).

    Returns
    -------
    layers : list of dict
        Per layer ``{"nodes": [{"name", "inputs": [E_e, E_c], "output"}], "passed": [...]}``.
    output : str
        The signal that is Γ.

    Raises
    ------
    ValueError
        For fewer than one input.

    References
    ----------
    Tu & Lee (2004), Fig. 4 and Eqs. (11)–(13).
    """
    if inputs < 1:
        raise ValueError(f"the cascade needs at least one input, got {inputs}")
    signals = [f"s{j}" for j in range(1, inputs + 1)]
    layers: list[dict[str, Any]] = []
    while len(signals) > 1:
        depth = len(layers) + 1
        nodes: list[dict[str, Any]] = [
            {"name": f"F{depth}_{m}", "inputs": [signals[k], signals[k + 1]], "output": f"y{depth}_{m}"}
            for m, k in enumerate(range(0, len(signals) - 1, 2), start=1)
        ]
        passed = [signals[-1]] if len(signals) % 2 else []
        layers.append({"layer": depth, "nodes": nodes, "passed": passed})
        signals = [node["output"] for node in nodes] + passed
    return layers, signals[0]


def cascade_description(
    scaling_factors, gains, labels: int = 7, levels=None, node_files=None, poles=None, normalization=None
) -> dict:
    """The whole MIMO MLFLC (Figs. 4–5) as JSON-ready data.

    Parameters
    ----------
    scaling_factors : array_like, shape (3, 6)
        Normalized G_l,j; row l multiplies x = Y − Y_d over [θ1, θ̇1, θ2, θ̇2, θ3, θ̇3].
    gains : array_like, shape (3,)
        De-normalized G_l,u, N·m.
    labels, levels
        The FSC's shape, as for :func:`node_fll`.
    node_files : dict, optional
        Format → file name of the shared node (relative to the JSON file).
    poles : sequence of complex, optional
        The design's poles, when the factors come from them (Sections V–VI, E4).
    normalization : float, optional
        The divisor of the characteristic coefficients used with ``poles`` (Eq. 30).
    """
    matrix = np.asarray(scaling_factors, dtype=float)
    g = np.asarray(gains, dtype=float)
    if matrix.shape != (3, 6):
        raise ValueError(f"scaling factors must be 3 x 6, got {matrix.shape}")
    if g.shape != (3,):
        raise ValueError(f"three gains G_u are needed, got {g.size}")
    lv = fuzzy.output_levels(labels, levels)
    files = dict(node_files or {})
    layers, output = cascade_layers(matrix.shape[1])
    for layer in layers:
        for node in layer["nodes"]:
            node["files"] = files
    return {
        "description": "MIMO Multi-Layer Fuzzy Logic Controller of Tu & Lee (2004), Figs. 3-5",
        "written_by": f"mlflc {__version__}",
        "errors": list(COORDINATES["error"]),
        "error_definition": "x = Y - Y_d (rad, rad/s), in the order of 'errors'",
        "scaled_inputs": "s_j = G_l,j * x_j for controller l (Eq. 9)",
        "output_sign": "u_l = -G_l,u * Gamma_l (Eq. 16), N*m",
        "fsc": {
            "labels": labels,
            "output_levels": lv.tolist(),
            "inputs": list(INPUT_NAMES),
            "output": OUTPUT_NAME,
            "files": files,
            "shared": "every FSC of every Gamma_l is this one node",
        },
        "layers": layers,
        "output": output,
        "controllers": [
            {"name": f"Gamma_{l + 1}", "scaling_factors": matrix[l].tolist(), "gain": float(g[l])} for l in range(3)
        ],
        "scaling_factors": matrix.tolist(),
        "gains": g.tolist(),
        "gain_units": "N*m",
        "poles": None if poles is None else [design.pole_text(p) for p in poles],
        "normalization": None if normalization is None else float(normalization),
    }


def export_paths(out_dir, formats=FORMATS) -> list[Path]:
    """The files :func:`export_controller` writes: one node file per format, then the JSON.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The output folder.
    formats : sequence of str, optional
        Node file formats, from :data:`FORMATS` (all by default).

    Returns
    -------
    list of pathlib.Path
        The node files in the order of ``formats``, then the cascade's JSON.

    Raises
    ------
    ValueError
        For a format not in :data:`FORMATS`.
    """
    unknown = [f for f in formats if f not in FORMATS]
    if unknown:
        raise ValueError(f"unknown format {unknown[0]!r}; expected one of {', '.join(FORMATS)}")
    out = Path(out_dir)
    return [out / f"{NODE_STEM}.{f}" for f in formats] + [out / CASCADE_FILE]


def export_controller(
    out_dir,
    scaling_factors,
    gains,
    labels: int = 7,
    levels=None,
    formats=FORMATS,
    poles=None,
    normalization=None,
    force: bool = False,
) -> list[Path]:
    """Write the shared FSC node in each format and ``cascade.json`` into ``out_dir``.

    All files are written under temporary names (:func:`mlflc.storage.atomic_write`) and
    renamed only when every one is complete, so a failure while writing leaves none of them;
    an existing file is an error unless ``force``. An export into the same folder by another
    process is waited for (:class:`mlflc.storage.OutputLock`).

    Parameters
    ----------
    out_dir : str or Path
        Folder (created if missing).
    scaling_factors, gains, labels, levels, poles, normalization
        As for :func:`cascade_description`.
    formats : sequence of str
        Any of :data:`FORMATS`.
    force : bool
        Replace existing files.

    Returns
    -------
    list of Path
        The files written, nodes first.

    Raises
    ------
    FileExistsError
        A target exists and ``force`` is false (nothing is written).
    ValueError
        Unknown format, bad labels, levels, factors or gains (nothing is written).
    """
    paths = export_paths(out_dir, formats)
    node_texts = {f: NODE_WRITERS[f](labels, levels) for f in formats}
    description = cascade_description(
        scaling_factors, gains, labels, levels, {f: f"{NODE_STEM}.{f}" for f in formats}, poles, normalization
    )
    texts = [*node_texts.values(), json.dumps(description, indent=2, ensure_ascii=False) + "\n"]
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    with ExitStack() as stack:
        # One export at a time into the folder: a second one waits, then finds the files there.
        stack.enter_context(OutputLock(paths[-1], "export", wait=True))
        existing = [p for p in paths if p.exists()]
        if existing and not force:
            raise FileExistsError(f"{existing[0]}: exists (use --force to replace it)")
        for path, text in zip(paths, texts):
            tmp = stack.enter_context(atomic_write(path))
            Path(tmp).write_text(text, encoding="utf-8")
    return paths
