"""mlflc — the Multi-Layer Fuzzy Logic Controller of Tu & Lee (2004) on a three-link biped.

Python API (mirrors the command line)::

    import mlflc
    exp = mlflc.load_config("configs/varying_speed.yaml", ["simulation.duration=2"])
    result = mlflc.simulate(exp)
    result.metrics["performance_index"]
    mlflc.design.scaling_factors([-0.1794, -6+5j, -6-5j, 6+5j, 6-5j], 62.8)
    mlflc.fuzzy.fsc(e, ec, labels=7)

Heavy modules load on first use, so that ``mlflc --help`` stays fast.
"""

from importlib import import_module

__version__ = "0.1.0"
__all__ = ["__version__", "config", "design", "fuzzy", "gait", "load_config", "model", "results", "simulate"]

_LAZY = {"load_config": ("config", "load_config"), "simulate": ("simulation", "simulate")}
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
    "reference",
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
