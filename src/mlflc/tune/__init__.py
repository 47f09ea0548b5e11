"""``mlflc tune``: a search (Optuna) for designs that pass every scenario, certified on held-out starts.

==============  ==================================================================
``spec``        the tune spec: scenarios, space, objectives, constraints, protocol
``evaluate``    a trial's members, their measures, and when a trial is lost
``search``      the study: storage, resume, samplers, the count toward the total
``runner``      the trials' walks on the variants engine, several in flight
``certify``     the best designs walked again from held-out starts, and their gaits
``store``       ``tune.h5`` and ``best.yaml``
``report``      ``report.md``, ``report.html`` and their figures
==============  ==================================================================
"""

from .spec import TuneError, TuneSpec, load_spec

__all__ = ["TuneError", "TuneSpec", "load_spec"]
