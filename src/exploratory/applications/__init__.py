"""Applications built on the library's machinery: exploratory mean-variance portfolio selection
(:mod:`.emv`), its markets (:mod:`.market`), the out-of-sample protocol and the plug-in baseline
(:mod:`.emv_learn`), the library's martingale learner (:mod:`.emv_martingale`) and Wang and
Zhou's EMV algorithm (:mod:`.emv_wang_zhou`)."""

from .emv import EMVProblem, EMVSolution, multiplier, solve_emv
from .emv_learn import (
    LinearPortfolio,
    OutOfSample,
    out_of_sample,
    plug_in,
    regime_terminal_moments,
    terminal_moments,
)
from .emv_martingale import MartingaleRun, martingale_learner
from .emv_wang_zhou import EMVRun, emv_algorithm
from .market import Market, MarketPaths, RegimeMarket, wealth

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
    "plug_in",
    "terminal_moments",
    "regime_terminal_moments",
    "MartingaleRun",
    "martingale_learner",
    "EMVRun",
    "emv_algorithm",
]
