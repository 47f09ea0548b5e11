"""mlflc — the Multi-Layer Fuzzy Logic Controller of Tu & Lee (2004) on a three-link biped.

Python API (mirrors the command line)::

    import mlflc
    exp = mlflc.load_config("configs/varying_speed.yaml", ["simulation.duration=2"])
    run = mlflc.simulate(exp)                  # an mlflc.Run: run.q, run.steps, run.metrics, ...
    run.metrics["performance_index"]
    mlflc.plots.draw("trajectories", [run])    # drawn without writing a file
    folder = run.save("runs")                  # a run directory, as `mlflc run` writes
    mlflc.Run.load(folder)                     # the same run, read back
    mlflc.design.scaling_factors([-0.1794, -6+5j, -6-5j, 6+5j, 6-5j], 62.8)
    mlflc.fuzzy.fsc(e, ec, labels=7)

Heavy modules load on first use, so that ``mlflc --help`` stays fast.
"""

from importlib import import_module

__version__ = "0.1.0"
__all__ = ["Run", "__version__", "config", "design", "fuzzy", "gait", "load_config", "model", "results", "simulate"]

_LAZY = {"load_config": ("config", "load_config"), "simulate": ("simulation", "simulate"), "Run": ("run", "Run")}
_MODULES = {
    "design",
    "export",
    "fuzzy",
    "gait",
    "model",
    "config",
    "results",
    "metrics",
    "plots",
    "sweep",
    "paper",
    "status",
    "simulation",
    "stability",
    "lemma3",
}


def __getattr__(name):
    if name in _LAZY:
        module, attr = _LAZY[name]
        return getattr(import_module(f".{module}", __name__), attr)
    if name in _MODULES:
        return import_module(f".{name}", __name__)
    raise AttributeError(f"module 'mlflc' has no attribute {name!r}")
