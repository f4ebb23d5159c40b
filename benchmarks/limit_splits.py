"""The problems, seeds, budgets and criteria on which the learners are judged against the
information limit, in every setting (``benchmarks/learning_limit.py``).

Fixed (committed) before any change of the learners that this comparison may prompt:

* ``limit`` is the held-out split: problems of the random families
  (:mod:`exploratory.testing.family`) with seeds no benchmark had used, ten learner seeds per
  problem. It is run once the learners are settled, and reported as it comes out.
* ``limit-finite-2`` is a second held-out split for the finite-horizon setting alone (problems
  and seeds no benchmark had used), fixed when the finite-horizon rows of ``limit`` had shown
  episodic q-learning far below the limit, before the redesign of that learner was begun.
* ``limit-finite-3`` is a third held-out split for the finite-horizon setting alone (problems
  and seeds no benchmark had used), fixed when ``limit-finite-2`` had shown the redesigned
  q-learner short of the limit, before the generator form of its q (``FiniteQConfig.q_form``)
  was run on it.
* ``limit-finite-4`` is a fourth held-out split for the finite-horizon setting alone (problems
  and seeds no benchmark had used), fixed when ``limit-finite-3`` had shown the generator form
  short of the limit, and had become development for the change it prompted (J's weights with
  its own Hessian, ``FiniteQConfig.weights``, and time polynomials of degree 9), before that
  change was run on it.
* ``limit-matrix-3`` is a third held-out split for the matrix setting alone (problems and
  seeds no benchmark had used), fixed when development runs had shown the noise fit's
  calibration check stopping the reweighting after its first pass where the noise has fewer
  Brownian motions than states, before the corrected check was run on it.
* ``limit-matrix-4`` is a fourth held-out split for the matrix setting alone (problems and
  seeds no benchmark had used), fixed when ``limit-matrix-3`` had shown both matrix learners
  short of the limit on the problems of three states and one Brownian motion, and had become
  development for the change it prompted (the noise tensor of the lowest rank the residuals
  allow), before that change was run on it.
* ``limit-dev`` is for development: other problems, five learner seeds.
* ``limit-matrix-2`` is a second held-out split for the matrix setting alone (problems and
  seeds no benchmark had used), fixed when the matrix rows of ``limit`` had prompted a change of
  the noise fit (for n > 1 only; the scalar settings' learners are unchanged, bit for bit).

**Independent noise per run.** A run's learner and environment streams come from
``SeedSequence([tag, problem seed, learner seed])`` (:func:`run_seed`), so that no two runs
share their noise; a split's share of successes then estimates an expectation, and its
binomial interval means what it says. (The earlier benchmarks seeded every problem's
environment with the learner seed alone, so a seed's noise was nearly the same on every
problem of a split.)

**The criterion.** A run succeeds within a tolerance when the worst of its three exact gaps is
within it: the gap left over X0 ~ U(-2, 2) and the gaps at x0 = -1 and +1 (in a matrix
problem, x0 = (s, ..., s)); ``exploratory.learn.scoring.score_policy`` computes them. In the
ergodic setting the three are one figure, the long-run average's gap.
"""

from __future__ import annotations

#: Per setting: the problem seeds of its family, and the budgets (environment steps).
SPLITS = {
    "limit": {
        "scalar": range(9000, 9040),
        "matrix": range(9000, 9020),
        "finite": range(9000, 9030),
        "ergodic": range(9000, 9030),
        "seeds": tuple(range(900, 910)),
    },
    "limit-matrix-2": {
        "matrix": range(9200, 9220),
        "seeds": tuple(range(920, 930)),
    },
    "limit-finite-2": {
        "finite": range(9300, 9330),
        "seeds": tuple(range(930, 940)),
    },
    "limit-finite-3": {
        "finite": range(9600, 9630),
        "seeds": tuple(range(960, 970)),
    },
    "limit-finite-4": {
        "finite": range(9700, 9730),
        "seeds": tuple(range(970, 980)),
    },
    "limit-matrix-3": {
        "matrix": range(9800, 9820),
        "seeds": tuple(range(980, 990)),
    },
    "limit-matrix-4": {
        "matrix": range(9900, 9920),
        "seeds": tuple(range(990, 1000)),
    },
    "limit-dev": {
        "scalar": range(9500, 9510),
        "matrix": range(9500, 9505),
        "finite": range(9500, 9510),
        "ergodic": range(9500, 9510),
        "seeds": tuple(range(950, 955)),
    },
}
BUDGETS = {
    "scalar": (10_000, 50_000),
    "matrix": (50_000,),
    "finite": (20_000, 50_000),
    "ergodic": (20_000, 50_000),
}
TOLERANCES = (1e-2, 2e-3)
DT = 0.01
COPIES = 10  # environment copies, as ``exploratory learn`` runs the learners
#: Distinguishes the settings' streams (the families' problem seeds overlap).
TAGS = {"scalar": 1, "matrix": 2, "finite": 3, "ergodic": 4}
#: The status of each split's results (``benchmarks/results/provenance.json`` repeats it).
STATUS = {
    "limit": "held out: fixed before any change of the learners this comparison prompted",
    "limit-dev": "development",
    "limit-finite-2": "held out: fixed before the redesign of the finite-horizon q-learner was "
    "begun (the change the finite-horizon rows of the split limit prompted)",
    "limit-matrix-2": "held out: fixed before the matrix learners' noise-fit change was run on it "
    "(the change the matrix rows of the split limit prompted)",
    "limit-finite-3": "held out: fixed before the finite-horizon q-learner's generator form was "
    "run on it (the change the split limit-finite-2 prompted)",
    "limit-matrix-3": "held out: fixed before the noise fit's corrected calibration check was "
    "run on it (the change development runs of the matrix learners prompted)",
    "limit-matrix-4": "held out: fixed before the noise fit of the lowest rank the residuals "
    "allow was run on it (the change the split limit-matrix-3 prompted)",
    "limit-finite-4": "held out: fixed before the finite-horizon q-learner's value weights and "
    "degree-9 time polynomials were run on it (the change the split limit-finite-3 prompted)",
}


def run_seed(setting: str, problem: int, seed: int) -> int:
    """The seed of one run, ``_streams.run_seed(TAGS[setting], problem, seed)``: a 63-bit
    integer drawn from ``SeedSequence([TAGS[setting], problem, seed])``, so that every
    (setting, problem, seed) has its own stream."""
    from _streams import run_seed as streams_seed

    return streams_seed(TAGS[setting], problem, seed)
