"""How long a walker lasts on rough ground: its mean first-passage time (MFPT), the expected number of steps
before it falls, with an interval, from long walks or from the metastable Markov chain of its step-to-step map
(:mod:`mlflc.robustness.mfpt`; pure numerics on numpy and scipy, after Byl & Tedrake, "Metastable walking
machines", IJRR 28(8), 2009).
"""
