"""Applications built on the library's machinery: exploratory mean-variance portfolio selection
(:mod:`.emv`), its markets (:mod:`.market`), the out-of-sample protocol, the learners' result
and the plug-in baseline (:mod:`.emv_learn`), the library's martingale learner
(:mod:`.emv_martingale`), Wang and Zhou's EMV algorithm (:mod:`.emv_wang_zhou`), Jia and
Zhou's mean-variance actor-critic (:mod:`.emv_jia_zhou`), and the log-utility Merton problem
(:mod:`.merton`)."""

from .emv import EMVProblem, EMVSolution, multiplier, solve_emv
from .emv_learn import (
    EMVResult,
    LinearPortfolio,
    OutOfSample,
    out_of_sample,
    plug_in_portfolio,
    regime_terminal_moments,
    terminal_moments,
)
from .emv_martingale import martingale_learner
from .emv_wang_zhou import emv_algorithm
from .market import Market, MarketPaths, RegimeMarket, wealth
from .merton import MertonProblem, MertonSolution, fraction_error, solve_merton

__all__ = [
    "EMVProblem",
    "EMVSolution",
    "solve_emv",
    "multiplier",
    "Market",
    "RegimeMarket",
    "MarketPaths",
    "wealth",
    "LinearPortfolio",
    "OutOfSample",
    "out_of_sample",
    "EMVResult",
    "plug_in_portfolio",
    "terminal_moments",
    "regime_terminal_moments",
    "martingale_learner",
    "emv_algorithm",
    "MertonProblem",
    "MertonSolution",
    "solve_merton",
    "fraction_error",
]
