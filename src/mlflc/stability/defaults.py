"""The defaults of a stability analysis, defined once for the library and the command line.

:class:`mlflc.stability.StabilityOptions`, :class:`~mlflc.stability.PushOptions`,
:class:`~mlflc.stability.BasinOptions` and the estimators take their defaults from here, and so do
``mlflc stability``'s options and help. Nothing is imported, so that the command line can read
this at start-up without loading the analysis (``mlflc.stability`` loads its parts when used).
"""

#: Perturbed starts of the least-squares fit (and runs of each other estimate).
MEMBERS = 1200
#: Finite-difference step, in units of the map's roughness.
FD_SCALE = 4.0
#: Standard deviation of the least-squares fit's perturbations, in units of the map's roughness.
FIT_SCALE = 2.0
#: Steps of the predicted-against-observed decay check.
DECAY_STEPS = 3
#: Steps a disturbed walk must make to count as surviving.
SURVIVE_STEPS = 10
#: Dithered starts per candidate disturbance (all must survive).
REPEATS = 3
#: Bisection tolerance of the largest payload and touchdown force, kg.
LOAD_TOLERANCE = 0.5
#: Seed of every random draw.
SEED = 0
#: The step pushed (1 = the first from the fixed point), when in it the push starts (fraction of
#: T_m), how long it lasts (s), and the bisection's tolerance (N·s).
PUSH_STEP = 1
PUSH_PHASE = 0.5
PUSH_DURATION = 0.05
PUSH_TOLERANCE = 0.5
#: Steps walked from each start of a basin slice.
BASIN_STEPS = 20
#: Basin range of an angle offset (deg) and of a rate offset (deg/s), and the count of each axis.
BASIN_ANGLE_RANGE = (-10.0, 10.0)
BASIN_RATE_RANGE = (-120.0, 120.0)
BASIN_COUNT = 21
