"""engine.adaptive_learning: a job without targets returns the state it starts from only when
that state's beta is the solution of its own sums with the job's settings."""

from dataclasses import replace

import numpy as np

from ship_motion_predictor.engine.adaptive import AdaptiveConfig
from ship_motion_predictor.engine.adaptive_learning import (
    LearnJob,
    LearnState,
    LearnTarget,
    learn,
    settings_from,
    solve,
)

N_C, P, N_R = 3, 4, 2


def _learnt(settings, n_targets=200, seed=1):
    rng = np.random.default_rng(seed)
    beta = rng.normal(size=(N_C, P))
    targets = []
    for _ in range(n_targets):
        x = rng.normal(size=(N_C, P))
        prior = rng.normal(size=N_C)
        y = float(prior[0] + x[0] @ beta[0] + 0.01 * rng.normal())
        targets.append(LearnTarget(y, np.arange(N_C), x, prior, np.zeros(N_C), np.zeros(N_C)))
    return learn(LearnJob(LearnState.empty(N_C, P), targets, settings))


def _solved(st, c):
    prior = c.prior_samples * np.exp(-st.updates * c.dt / c.prior_memory_s)
    return solve(st.A, st.b, st.n, prior, c.ridge, c.n_r)


def test_no_targets_on_a_solved_state_is_that_state():
    c = settings_from(AdaptiveConfig(), 0.1, N_R)
    st = _learnt(c)
    assert np.abs(st.beta).max() > 0.1  # something was learnt
    again = learn(LearnJob(st, [], c))
    for mine, recomputed in zip((again.beta, again.beta_r), _solved(st, c)):
        np.testing.assert_array_equal(mine, recomputed)


def test_a_scaled_state_or_other_settings_are_solved_again():
    c = settings_from(AdaptiveConfig(), 0.1, N_R)
    st = _learnt(c)
    scaled = st.scaled(0.5)  # the sums halved, the updates (the prior's age) reset
    after = learn(LearnJob(scaled, [], c))
    np.testing.assert_array_equal(after.beta, _solved(scaled, c)[0])
    assert not np.allclose(after.beta, st.beta, rtol=1e-3)
    other = replace(c, prior_samples=1e6)  # a much heavier prior: beta shrinks
    shrunk = learn(LearnJob(st, [], other))
    np.testing.assert_array_equal(shrunk.beta, _solved(st, other)[0])
    assert np.abs(shrunk.beta).max() < 0.5 * np.abs(st.beta).max()
