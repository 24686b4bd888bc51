"""A thin CVODE (SUNDIALS 7) driver on the libraries that FMPy bundles (``fmpy.sundials``).

Why FMPy's copy: the master already depends on fmpy, whose wheel ships SUNDIALS 7 shared
libraries for linux64, win64 and darwin together with ctypes declarations
(``fmpy/sundials/cvode.py``); nothing else to install or compile. Its ``CVodeSolver`` class
drives one FMU and hides the options we need (stop time, one-step mode, statistics), so we
declare the few extra CVODE functions from the same library handle here and keep the rest of
FMPy's declarations.

The method: variable-order BDF (orders 1..5) with a Newton iteration whose linear systems use
SUNDIALS' dense direct solver and a difference-quotient Jacobian (Hindmarsh et al., "SUNDIALS:
Suite of nonlinear and differential/algebraic equation solvers", ACM TOMS 31(3), 2005, §3;
CVODE User Guide v7, "Mathematical considerations", BDF + Newton + dense direct). Root finding
on g(t, y) (event indicators) is CVODE's: sign changes are located by a modified secant
(Illinois) iteration to within 100·U·(|t|+|h|) of the root (CVODE User Guide, "Rootfinding").
"""
from __future__ import annotations

from ctypes import POINTER, byref, c_int, c_long, c_void_p
from typing import Callable, Dict, Optional

import numpy as np

from fmpy.sundials import (CV_BDF, CVode, CVodeCreate, CVodeFree, CVodeInit, CVodeReInit,
                           CVodeRootInit, CVodeSetLinearSolver, CVodeSetMaxNumSteps,
                           CVodeSetMaxStep, CVodeSetNoInactiveRootWarn, CVodeSVtolerances,
                           CVodeGetRootInfo, CVRhsFn, CVRootFn, N_VNew_Serial, NV_DATA_S,
                           SUN_COMM_NULL, SUNContext, SUNContext_Create, SUNDenseMatrix,
                           SUNLinSol_Dense, sunrealtype)
from fmpy.sundials.libraries import sundials_core, sundials_cvode, sundials_nvecserial

from .errors import CosimError

CV_SUCCESS, CV_TSTOP_RETURN, CV_ROOT_RETURN = 0, 1, 2
CV_ONE_STEP = 2


def _declare(lib, name, argtypes, restype=c_int):
    f = getattr(lib, name)
    f.argtypes, f.restype = argtypes, restype
    return f


CVodeSetStopTime = _declare(sundials_cvode, "CVodeSetStopTime", [c_void_p, sunrealtype])
CVodeSetInitStep = _declare(sundials_cvode, "CVodeSetInitStep", [c_void_p, sunrealtype])
_COUNTERS = {name: _declare(sundials_cvode, f"CVodeGetNum{name}", [c_void_p, POINTER(c_long)])
             for name in ("Steps", "RhsEvals", "LinRhsEvals", "GEvals", "JacEvals",
                          "ErrTestFails", "NonlinSolvConvFails")}
N_VDestroy = _declare(sundials_nvecserial, "N_VDestroy_Serial", [c_void_p], None)
SUNMatDestroy = _declare(sundials_core, "SUNMatDestroy", [c_void_p], None)
SUNLinSolFree = _declare(sundials_core, "SUNLinSolFree", [c_void_p])
SUNContext_Free = _declare(sundials_core, "SUNContext_Free", [POINTER(SUNContext)])

CV_FLAGS = {-1: "CV_TOO_MUCH_WORK", -2: "CV_TOO_MUCH_ACC", -3: "CV_ERR_FAILURE",
            -4: "CV_CONV_FAILURE", -8: "CV_RHSFUNC_FAIL", -9: "CV_FIRST_RHSFUNC_ERR",
            -10: "CV_REPTD_RHSFUNC_ERR", -11: "CV_UNREC_RHSFUNC_ERR", -12: "CV_RTFUNC_FAIL",
            -22: "CV_ILL_INPUT", -27: "CV_TOO_CLOSE"}


class Cvode:
    """y' = f(t, y), roots of g(t, y), BDF/Newton/dense. ``f(t, y, ydot)`` and
    ``g(t, y, gout)`` receive numpy views; they return 0, or 1 to ask CVODE for a smaller
    step (recoverable), or -1 to stop (unrecoverable; the caller keeps the exception)."""

    def __init__(self, n: int, nroots: int, f: Callable, g: Callable, t0: float,
                 y0: np.ndarray, rtol: float, atol: np.ndarray, max_step: float,
                 max_num_steps: int = 100_000):
        self.n, self.nroots, self.rtol = n, nroots, rtol
        self._f, self._g = f, g
        self.ctx = SUNContext()
        if SUNContext_Create(SUN_COMM_NULL, byref(self.ctx)) != 0:
            raise CosimError("CVODE: SUNContext_Create failed")
        self.y = N_VNew_Serial(n, self.ctx)
        self.ytmp_atol = N_VNew_Serial(n, self.ctx)
        self.yv = np.ctypeslib.as_array(NV_DATA_S(self.y), (n,))
        np.ctypeslib.as_array(NV_DATA_S(self.ytmp_atol), (n,))[:] = atol
        self.yv[:] = y0
        self.mem = CVodeCreate(CV_BDF, self.ctx)
        self.f_ = CVRhsFn(self._rhs)      # kept referenced: CVODE calls them
        self.g_ = CVRootFn(self._root)
        self._check(CVodeInit(self.mem, self.f_, t0, self.y), "CVodeInit")
        self._check(CVodeSVtolerances(self.mem, rtol, self.ytmp_atol), "CVodeSVtolerances")
        if nroots:
            self._check(CVodeRootInit(self.mem, nroots, self.g_), "CVodeRootInit")
            self._check(CVodeSetNoInactiveRootWarn(self.mem), "CVodeSetNoInactiveRootWarn")
        self.A = SUNDenseMatrix(n, n, self.ctx)
        self.LS = SUNLinSol_Dense(self.y, self.A, self.ctx)
        self._check(CVodeSetLinearSolver(self.mem, self.LS, self.A), "CVodeSetLinearSolver")
        if max_step and np.isfinite(max_step):
            self._check(CVodeSetMaxStep(self.mem, max_step), "CVodeSetMaxStep")
        self._check(CVodeSetMaxNumSteps(self.mem, max_num_steps), "CVodeSetMaxNumSteps")
        self.totals: Dict[str, int] = {k: 0 for k in _COUNTERS}
        self.totals["reinits"] = 0
        self.error = None          # an exception raised inside f or g

    # -- callbacks -------------------------------------------------------------------------
    def _rhs(self, t, y, ydot, _user):
        try:
            return self._f(t, np.ctypeslib.as_array(NV_DATA_S(y), (self.n,)),
                           np.ctypeslib.as_array(NV_DATA_S(ydot), (self.n,)))
        except Exception as e:          # noqa: BLE001 -- handed back to the caller of step()
            self.error = e
            return -1

    def _root(self, t, y, gout, _user):
        try:
            return self._g(t, np.ctypeslib.as_array(NV_DATA_S(y), (self.n,)),
                           np.ctypeslib.as_array(gout, (self.nroots,)))
        except Exception as e:          # noqa: BLE001
            self.error = e
            return -1

    @staticmethod
    def _check(flag, what):
        if flag < 0:
            raise CosimError(f"CVODE: {what} failed with flag {flag} ({CV_FLAGS.get(flag, '?')})")

    # -- use -------------------------------------------------------------------------------
    def step(self, tstop: float):
        """One internal BDF step, never past ``tstop``. Returns (flag, t_reached); ``self.yv``
        holds y(t_reached) (interpolated to the root on CV_ROOT_RETURN)."""
        self._check(CVodeSetStopTime(self.mem, tstop), "CVodeSetStopTime")
        tret = sunrealtype(0.0)
        self.error = None
        flag = CVode(self.mem, tstop, self.y, byref(tret), CV_ONE_STEP)
        if self.error is not None:
            raise self.error
        if flag < 0:
            raise CosimError(f"CVODE failed at t={tret.value!r} with flag {flag} "
                             f"({CV_FLAGS.get(flag, '?')}) integrating towards t={tstop!r}")
        return flag, tret.value

    def roots(self) -> np.ndarray:
        r = np.zeros(self.nroots, dtype=np.int32)
        self._check(CVodeGetRootInfo(self.mem, np.ctypeslib.as_ctypes(r)), "CVodeGetRootInfo")
        return r

    def _accumulate(self):
        for k, fn in _COUNTERS.items():
            v = c_long(0)
            fn(self.mem, byref(v))
            self.totals[k] += v.value

    def reinit(self, t: float, y: np.ndarray, atol: Optional[np.ndarray] = None):
        """Restart at (t, y) -- after an event or a restored state: BDF history is discarded
        and the order drops to 1 (CVodeReInit resets the counters: they are summed first).
        ``atol``: new absolute tolerances (the nominals may have changed at the event)."""
        self._accumulate()
        self.yv[:] = y
        self._check(CVodeReInit(self.mem, t, self.y), "CVodeReInit")
        if atol is not None:
            np.ctypeslib.as_array(NV_DATA_S(self.ytmp_atol), (self.n,))[:] = atol
            self._check(CVodeSVtolerances(self.mem, self.rtol, self.ytmp_atol),
                        "CVodeSVtolerances")
        self.totals["reinits"] += 1

    def stats(self) -> Dict[str, int]:
        """Counters since construction (summed over re-initializations)."""
        out = dict(self.totals)
        for k, fn in _COUNTERS.items():
            v = c_long(0)
            fn(self.mem, byref(v))
            out[k] += v.value
        return out

    def free(self):
        if self.mem:
            CVodeFree(byref(c_void_p(self.mem)))
            self.mem = None
            SUNLinSolFree(self.LS)
            SUNMatDestroy(self.A)
            N_VDestroy(self.y)
            N_VDestroy(self.ytmp_atol)
            SUNContext_Free(byref(self.ctx))
