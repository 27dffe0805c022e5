"""The compiled 3CC-r step, for callers that keep many states in their own arrays.

:func:`threecc.step` checks and converts its arguments and allocates the new state on every
call. A caller that steps thousands of models every few milliseconds (the RL environment, six
shoulder models per arm) holds the states in float64 arrays and steps them in place with
:func:`step_many`, the kernel behind :func:`threecc.step`: it checks the loads, step lengths and
states exactly as :func:`threecc.step` does, before writing anything, and reports the first bad
element by a status code instead of raising.

``step_many(MA, MF, MR, TL, dt, F, R, holding, resting, LD, LR, out_MA, out_MF, out_MR)``
    Steps 1-D float64 arrays of states ``MA, MF, MR`` (%MVC) under the target loads `TL`
    (%MVC, held for the step) by `dt` (s: one element per model, or a single one for all),
    exactly, with the parameters ``F, R, holding, resting, LD, LR`` of
    :func:`model_constants`. The new states go to ``out_MA, out_MF, out_MR``, which may be the
    inputs themselves. Returns ``(status, index)``: :data:`OK`, or the first bad element's
    index and what is wrong with it (:data:`BAD_LOAD`, :data:`BAD_DT`, :data:`BAD_STATE`,
    :data:`BAD_SUM`; :func:`step_error` words it); nothing is written then.

Examples
--------
>>> import numpy as np
>>> import threecc
>>> from threecc import kernels
>>> params = threecc.Params.preset("cheema2020")
>>> constants = kernels.model_constants(params)
>>> MA, MF, MR = np.zeros(2), np.zeros(2), np.full(2, 100.0)
>>> dt = np.array([1.0])  # one step length for all, or one per model
>>> status, bad = kernels.step_many(MA, MF, MR, np.array([30.0, 0.0]), dt, *constants, MA, MF, MR)
>>> status == kernels.OK
True
>>> expected = threecc.step(threecc.State(0.0, 0.0, 100.0), 30.0, 1.0, params)
>>> bool(MA[0] == expected.MA)
True
>>> load = np.array([30.0, 101.0])
>>> status, bad = kernels.step_many(MA, MF, MR, load, dt, *constants, MA, MF, MR)
>>> kernels.step_error(status, MA[bad], MF[bad], MR[bad], 101.0, 1.0)
'load must be finite and within [0, 100] %MVC, got 101.0'
"""

from __future__ import annotations

from threecc._kernels import BAD_DT, BAD_LOAD, BAD_STATE, BAD_SUM, OK, step_many
from threecc._model import model_constants

__all__ = [
    "BAD_DT",
    "BAD_LOAD",
    "BAD_STATE",
    "BAD_SUM",
    "OK",
    "model_constants",
    "step_error",
    "step_many",
]


def step_error(status: int, MA: float, MF: float, MR: float, load: float, dt: float) -> str:
    """The message of :func:`threecc.step`'s ValueError for a status of :func:`step_many`.

    Parameters
    ----------
    status : int
        :data:`BAD_LOAD`, :data:`BAD_DT`, :data:`BAD_STATE` or :data:`BAD_SUM`.
    MA, MF, MR, load, dt : float
        The bad element's state, load and step length.

    Returns
    -------
    str
        What is wrong, with the value given.
    """
    if status == BAD_LOAD:
        return f"load must be finite and within [0, 100] %MVC, got {load!r}"
    if status == BAD_DT:
        return f"dt must be finite and >= 0 s, got {dt!r}"
    if status == BAD_STATE:
        return f"state: MA, MF, MR must be finite and within [0, 100] %MVC, got {(MA, MF, MR)!r}"
    return f"state: MA + MF + MR must be 100 %MVC, got {MA + MF + MR!r}"
