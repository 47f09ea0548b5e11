"""The MFPT estimators of :mod:`mlflc.robustness.mfpt` against references computed here, not by the module.

The references: the closed forms of a geometric walk ((1 − p)/p steps completed before the fall, the
one-sided Clopper–Pearson bound 1 − (1 − level)^(1/S) with no fall), the censored geometric likelihood
maximised numerically with scipy, scipy's exact binomial interval, and the fundamental matrix (I − Q)⁻¹ and
the left Perron vector of synthetic chains with known transition matrices. Coverage is measured over seeds.
"""

import math

import numpy as np
import pytest
from scipy import linalg, optimize, stats

from mlflc.robustness.mfpt import chain_estimate, long_walk_estimate, transition_counts

#: Per-step fall probabilities of the 5 mesh states of a metastable chain (MFPT ≈ 66 steps)...
RARE_FALLS = np.array([0.002, 0.005, 0.01, 0.02, 0.04])
#: ...and of a short-lived one (MFPT ≈ 2 steps), where counting the falling step or not differs by half.
FREQUENT_FALLS = np.array([0.2, 0.3, 0.4, 0.25, 0.35])
#: Where a step that does not fall leads (rows sum to 1): mostly to neighbouring states.
MOVES = np.array(
    [
        [0.50, 0.30, 0.10, 0.05, 0.05],
        [0.20, 0.40, 0.20, 0.10, 0.10],
        [0.10, 0.20, 0.40, 0.20, 0.10],
        [0.10, 0.10, 0.20, 0.40, 0.20],
        [0.05, 0.05, 0.10, 0.30, 0.50],
    ]
)


def chain(falls: np.ndarray) -> np.ndarray:
    """The (5, 6) transition matrix of MOVES with per-state fall probabilities ``falls`` (column 5: fell)."""
    return np.hstack([MOVES * (1 - falls)[:, np.newaxis], falls[:, np.newaxis]])


def quasi_stationary(transient: np.ndarray) -> tuple[float, np.ndarray]:
    """The largest eigenvalue of Q and its left eigenvector normalised to sum 1 (scipy, left=True)."""
    values, left = linalg.eig(transient, left=True, right=False)
    top = int(np.argmax(values.real))
    vector = np.abs(left[:, top].real)
    return float(values[top].real), vector / vector.sum()


def true_mfpt(matrix: np.ndarray, start: np.ndarray | None = None) -> float:
    """Steps completed before the fall from ``start`` (default π): start · (I − Q)⁻¹ 1 − 1, by the inverse."""
    transient = matrix[:, :-1]
    start = quasi_stationary(transient)[1] if start is None else start
    fundamental = np.linalg.inv(np.eye(len(transient)) - transient)
    return float(start @ fundamental.sum(axis=1)) - 1


def sample_steps(matrix: np.ndarray, per_state: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``per_state`` steps from each mesh state, as Byl & Tedrake sample a mesh: (origins, destinations)."""
    origin = np.repeat(np.arange(len(matrix)), per_state)
    destination = (rng.random(origin.size)[:, np.newaxis] > matrix.cumsum(axis=1)[origin]).sum(axis=1)
    return origin, destination


def walk_chain(matrix: np.ndarray, walks: int, budget: int, rng: np.random.Generator):
    """Walks of the chain from its quasi-stationary distribution, each until it falls or completes ``budget``.

    Returns (steps completed per walk, fell per walk, origins, destinations of every step taken).
    """
    n = len(matrix)
    state = rng.choice(n, size=walks, p=quasi_stationary(matrix[:, :-1])[1])
    steps = np.zeros(walks, dtype=int)
    alive = np.ones(walks, dtype=bool)
    origins, destinations = [], []
    cumulative = matrix.cumsum(axis=1)
    for _ in range(budget):
        walking = np.flatnonzero(alive)
        if walking.size == 0:
            break
        nxt = (rng.random(walking.size)[:, np.newaxis] > cumulative[state[walking]]).sum(axis=1)
        origins.append(state[walking])
        destinations.append(nxt)
        fallen = nxt == n
        alive[walking[fallen]] = False
        steps[walking[~fallen]] += 1
        state[walking[~fallen]] = nxt[~fallen]
    return steps, ~alive, np.concatenate(origins), np.concatenate(destinations)


def geometric_walks(p: float, walks: int, budget: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Walks falling with probability p on each step, stopped unfallen after ``budget`` steps: (steps, fell)."""
    before_fall = rng.geometric(p, size=walks) - 1  # numpy's geometric counts the falling step too
    return np.minimum(before_fall, budget), before_fall < budget


# Long walks


def test_the_long_walk_estimate_maximises_the_censored_geometric_likelihood():
    steps, fell = geometric_walks(0.03, walks=40, budget=60, rng=np.random.default_rng(1))
    assert 0 < fell.sum() < fell.size  # both falls and censored walks

    def minus_log_likelihood(p: float) -> float:
        # A fall after k completed steps: P(K = k) = geom.pmf(k + 1); a walk stopped at k: P(K ≥ k) = geom.sf(k).
        return -float(stats.geom.logpmf(steps[fell] + 1, p).sum() + stats.geom.logsf(steps[~fell], p).sum())

    p_hat = optimize.minimize_scalar(minus_log_likelihood, bounds=(1e-6, 1 - 1e-6), method="bounded").x
    estimate = long_walk_estimate(steps, fell)
    assert estimate.value == pytest.approx((1 - p_hat) / p_hat, rel=1e-4)
    assert (estimate.method, estimate.bounded, estimate.falls, estimate.steps) == (
        "long_walks",
        True,
        fell.sum(),
        steps.sum(),
    )


@pytest.mark.parametrize("level", [0.95, 0.8])
def test_the_long_walk_interval_is_the_exact_binomial_interval_of_the_fall_probability(level):
    steps, fell = geometric_walks(0.05, walks=25, budget=30, rng=np.random.default_rng(2))
    falls, trials = int(fell.sum()), int(steps.sum() + fell.sum())
    p_interval = stats.binomtest(falls, trials).proportion_ci(confidence_level=level, method="exact")
    estimate = long_walk_estimate(steps, fell, level=level)
    assert estimate.low == pytest.approx((1 - p_interval.high) / p_interval.high, rel=1e-9)
    assert estimate.high == pytest.approx((1 - p_interval.low) / p_interval.low, rel=1e-9)
    assert estimate.level == level


def test_the_long_walk_interval_covers_the_true_mfpt_at_its_level():
    p, seeds = 0.02, 1000
    truth = (1 - p) / p
    hits = 0
    for seed in range(seeds):
        steps, fell = geometric_walks(p, walks=20, budget=100, rng=np.random.default_rng(seed))
        estimate = long_walk_estimate(steps, fell)
        hits += estimate.low <= truth <= estimate.high
    # Clopper–Pearson is conservative: at least the level, less three binomial standard errors.
    assert 0.95 - 3 * math.sqrt(0.95 * 0.05 / seeds) <= hits / seeds <= 0.99


@pytest.mark.parametrize("level", [0.95, 0.9])
def test_no_fall_gives_a_one_sided_lower_bound(level):
    steps = [120, 300, 80]
    estimate = long_walk_estimate(steps, [False, False, False], level=level)
    p_high = 1 - (1 - level) ** (1 / sum(steps))
    assert estimate.low == pytest.approx((1 - p_high) / p_high, rel=1e-9)
    assert estimate.high == math.inf
    assert math.isnan(estimate.value)
    assert not estimate.bounded
    assert (estimate.falls, estimate.steps) == (0, 500)


def test_walks_of_no_step_and_no_fall_bound_nothing():
    estimate = long_walk_estimate([0, 0], [False, False])
    assert (estimate.low, estimate.high, estimate.bounded) == (0.0, math.inf, False)


def test_walks_that_all_fell_at_once_have_an_mfpt_of_zero():
    estimate = long_walk_estimate([0, 0, 0, 0], [True] * 4)
    assert estimate.value == 0.0
    assert estimate.low == 0.0
    p_low = 0.025 ** (1 / 4)  # Clopper–Pearson's lower end with every trial a fall
    assert estimate.high == pytest.approx((1 - p_low) / p_low)


# The chain


def test_transition_counts_tally_each_step():
    rng = np.random.default_rng(3)
    origin = rng.integers(0, 4, size=500)
    destination = rng.integers(0, 5, size=500)
    expected = np.zeros((4, 5), dtype=int)
    for x, y in zip(origin, destination):
        expected[x, y] += 1
    counts = transition_counts(origin, destination, n_states=4)
    np.testing.assert_array_equal(counts, expected)
    assert counts.shape == (4, 5)
    assert transition_counts([], [], n_states=2).sum() == 0


def test_a_single_state_chain_gives_the_geometric_mfpt():
    stayed, fell = 970, 30
    estimate = chain_estimate([[stayed, fell]], draws=200)
    p = fell / (stayed + fell)
    assert estimate.value == pytest.approx((1 - p) / p, rel=1e-12)
    assert estimate.from_start == pytest.approx((1 - p) / p, rel=1e-12)
    assert estimate.eigenvalue == pytest.approx(1 - p, rel=1e-12)
    assert (estimate.method, estimate.bounded, estimate.falls, estimate.steps) == ("chain", True, fell, stayed)


def test_the_chain_figures_are_those_of_the_fundamental_matrix():
    matrix = chain(RARE_FALLS)
    counts = np.rint(matrix * 10**6).astype(int)  # the empirical matrix is then the true one to 1e-6
    empirical = counts / counts.sum(axis=1, keepdims=True)
    eigenvalue, _ = quasi_stationary(empirical[:, :-1])
    estimate = chain_estimate(counts, draws=50)
    assert estimate.value == pytest.approx(true_mfpt(empirical), rel=1e-9)
    assert estimate.value == pytest.approx(eigenvalue / (1 - eigenvalue), rel=1e-9)
    assert estimate.eigenvalue == pytest.approx(eigenvalue, rel=1e-12)
    start = np.array([1.0, 0, 0, 0, 0])
    from_state_0 = chain_estimate(counts, start=start * 3, draws=50)  # normalised
    assert from_state_0.from_start == pytest.approx(true_mfpt(empirical, start), rel=1e-9)
    assert from_state_0.value == pytest.approx(estimate.value, rel=1e-12)


def test_the_chain_interval_covers_the_true_mfpt_at_its_level():
    matrix = chain(RARE_FALLS)
    truth = true_mfpt(matrix)
    true_eigenvalue, _ = quasi_stationary(matrix[:, :-1])
    seeds, hits, eigenvalue_hits = 200, 0, 0
    for seed in range(seeds):
        counts = transition_counts(*sample_steps(matrix, 200, np.random.default_rng(seed)), n_states=5)
        estimate = chain_estimate(counts, draws=400, seed=seed)
        if seed == 0:
            assert estimate.low <= truth <= estimate.high
        hits += estimate.low <= truth <= estimate.high
        eigenvalue_hits += estimate.eigenvalue_low <= true_eigenvalue <= estimate.eigenvalue_high
    assert 0.90 <= hits / seeds <= 0.99
    assert 0.90 <= eigenvalue_hits / seeds <= 0.99


@pytest.mark.parametrize("falls", [RARE_FALLS, FREQUENT_FALLS], ids=["rare", "frequent"])
def test_long_walks_and_the_chain_agree_on_the_same_steps(falls):
    """Walks from the quasi-stationary distribution: the two estimates of one process, from the same steps."""
    matrix = chain(falls)
    steps, fell, origin, destination = walk_chain(matrix, walks=3000, budget=200, rng=np.random.default_rng(4))
    walked = long_walk_estimate(steps, fell)
    chained = chain_estimate(transition_counts(origin, destination, n_states=5), draws=1000)
    assert (walked.falls, walked.steps) == (chained.falls, chained.steps)
    assert walked.low <= chained.value <= walked.high
    assert chained.low <= walked.value <= chained.high
    truth = true_mfpt(matrix)
    assert walked.low <= truth <= walked.high
    assert chained.low <= truth <= chained.high


def test_states_never_left_are_dropped_with_the_steps_into_them():
    # State 2 is never an origin: the steps into it are dropped, and the chain is that of states 0 and 1.
    counts = np.array([[50, 40, 7, 3], [30, 60, 5, 5], [0, 0, 0, 0]])
    reduced = np.array([[50, 40, 3], [30, 60, 5]])
    estimate = chain_estimate(counts, draws=50)
    empirical = reduced / reduced.sum(axis=1, keepdims=True)
    assert estimate.value == pytest.approx(true_mfpt(empirical), rel=1e-9)
    assert (estimate.falls, estimate.steps) == (8, 180)
    with pytest.raises(ValueError, match="start"):
        chain_estimate(counts, start=[0.5, 0.25, 0.25])


def test_a_state_that_cannot_reach_a_fall_leaves_the_mfpt_unbounded():
    # State 0 only ever returns to itself: a closed class without falls, λ = 1.
    counts = np.array([[40, 0, 0], [10, 25, 5]])
    estimate = chain_estimate(counts, draws=200)
    assert not estimate.bounded
    assert math.isnan(estimate.value)
    assert estimate.high == math.inf
    assert 0 < estimate.low < math.inf
    assert (estimate.eigenvalue, estimate.eigenvalue_high) == (1.0, 1.0)


def test_the_draws_are_reproducible_by_seed():
    counts = transition_counts(*sample_steps(chain(RARE_FALLS), 100, np.random.default_rng(5)), n_states=5)
    first, again = chain_estimate(counts, draws=100, seed=7), chain_estimate(counts, draws=100, seed=7)
    assert first == again
    assert chain_estimate(counts, draws=100, seed=8).low != first.low


# Bad input


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: long_walk_estimate([1, 2], [True]), "fell"),
        (lambda: long_walk_estimate([1, -2], [True, False]), "steps"),
        (lambda: long_walk_estimate([1.5, 2], [True, False]), "steps"),
        (lambda: long_walk_estimate([[1, 2]], [[True, False]]), "steps"),
        (lambda: long_walk_estimate([], []), "steps"),
        (lambda: long_walk_estimate([1, 2], [2, 0]), "fell"),
        (lambda: long_walk_estimate([1, 2], [True, False], level=1.0), "level"),
        (lambda: long_walk_estimate([1, 2], [True, False], level=0), "level"),
        (lambda: transition_counts([0, 1], [1], n_states=2), "destination"),
        (lambda: transition_counts([0, 2], [1, 1], n_states=2), "origin"),
        (lambda: transition_counts([0, 1], [1, 3], n_states=2), "destination"),
        (lambda: transition_counts([0, -1], [1, 1], n_states=2), "origin"),
        (lambda: transition_counts([0], [1], n_states=0), "n_states"),
        (lambda: chain_estimate([[1, 2, 3]]), "counts"),
        (lambda: chain_estimate([[1, -2]]), "counts"),
        (lambda: chain_estimate([[0, 0]]), "counts"),
        (lambda: chain_estimate([[1, 2]], start=[0.5, 0.5]), "start"),
        (lambda: chain_estimate([[1, 2]], start=[-1.0]), "start"),
        (lambda: chain_estimate([[1, 2]], level=1.5), "level"),
        (lambda: chain_estimate([[1, 2]], draws=0), "draws"),
    ],
)
def test_bad_input_raises_a_value_error_naming_the_argument(call, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        call()
