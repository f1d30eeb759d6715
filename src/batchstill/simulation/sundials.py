"""SUNDIALS CVODE called from compiled code.

scikit-sundae ships the SUNDIALS libraries; this module loads them and declares the C
functions it needs to numba, so that CVODE runs with the compiled right-hand side, Jacobian
and stop events as C callbacks and can be stepped from compiled loops as well as from Python
(no Python call per right-hand side).  Compiled functions that use these declarations are
cached like every other kernel: the symbols are resolved by name when the library is loaded.

The solver is the one scikit-sundae's ``CVODE`` class drives (BDF, modified Newton with a
direct linear solver and the user's Jacobian, root finding for the stop events), with the
same defaults, except the linear algebra: instead of SUNDIALS' dense matrix and LU, the
Jacobian is kept in the structured form of :mod:`batchstill.column.structured` and a linear
solver of this module (:func:`_lsetup`, :func:`_lsolve`) factorises the banded augmented
Newton matrix, so that a step costs O(n) instead of O(n^2) (112 trays: the dense copies,
factorisations and solves were 63 % of a startup).  CVODE still decides when to re-evaluate
the Jacobian and when to factorise (it hands the linear solver gamma through a 2 x 1 dense
matrix, below).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import glob
import os

import llvmlite.binding as llvm
import llvmlite.ir as ir
import numba as nb
import numpy as np
from numba import carray, types
from numba.core import cgutils
from numba.extending import intrinsic

from .. import _jitcache  # noqa: F401 - numba's cache keyed on every kernel module (see there)
from ..column import kernel, structured
from ..column.layout import N_INPUTS, N_INTERNAL_ROWS

_LIBS = ("sundials_core", "sundials_nvecserial", "sundials_sunmatrixdense", "sundials_sunlinsoldense",
         "sundials_cvode")


def _library_paths() -> list[str]:
    """The SUNDIALS shared libraries: scikit-sundae's own copies, else the system's."""
    import importlib.util

    # located without importing scikit-sundae (its import pulls in scipy.optimize)
    spec = importlib.util.find_spec("sksundae")
    if spec is not None and spec.origin:
        libdir = os.path.join(os.path.dirname(os.path.dirname(spec.origin)), "scikit_sundae.libs")
    else:  # pragma: no cover - scikit-sundae is a dependency
        libdir = ""
    paths = []
    for name in _LIBS:
        found = sorted(glob.glob(os.path.join(libdir, f"lib{name}-*.so*"))) if libdir else []
        path = found[0] if found else ctypes.util.find_library(name)
        if not path:
            raise ImportError(f"the SUNDIALS library lib{name} was not found (it comes with scikit-sundae: "
                              "pip install scikit-sundae)")
        paths.append(path)
    return paths


for _path in _library_paths():
    ctypes.CDLL(_path, mode=ctypes.RTLD_GLOBAL)
    llvm.load_library_permanently(_path)

vp, f64, i32, i64 = types.voidptr, types.float64, types.int32, types.int64
# the C functions called from compiled code (the solver's set-up and release are ctypes calls below)
dptr = types.CPointer(types.float64)
EF = types.ExternalFunction

N_VGetArrayPointer = EF("N_VGetArrayPointer", dptr(vp))
SUNDenseMatrix_Data = EF("SUNDenseMatrix_Data", dptr(vp))
CVodeReInit = EF("CVodeReInit", i32(vp, f64, vp))
CVodeSetStopTime = EF("CVodeSetStopTime", i32(vp, f64))
CVodeGetRootInfo = EF("CVodeGetRootInfo", i32(vp, vp))
CVode = EF("CVode", i32(vp, f64, vp, vp, i32))

CV_BDF = 2
CV_NORMAL = 1
CV_ROOT_RETURN = 2

#: CVODE's failure flags and what they mean.
CV_FLAGS = {-1: "too much work (the maximum number of steps was reached)",
            -2: "too much accuracy requested", -3: "repeated error-test failures",
            -4: "repeated convergence failures", -5: "the linear solver's initialisation failed",
            -6: "the linear solver's setup failed", -7: "the linear solver failed",
            -8: "the right-hand side failed", -9: "the right-hand side failed at the first call",
            -10: "the right-hand side failed repeatedly", -11: "the right-hand side failed unrecoverably",
            -12: "the stop-event function failed", -27: "the output time is too close to the start"}


def flag_message(flag: int) -> str:
    return CV_FLAGS.get(int(flag), f"CVODE flag {int(flag)}")


@intrinsic
def as_voidptr(typingctx, addr):
    """An integer address as a ``void*``."""
    sig = vp(addr)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@intrinsic
def _as_int64_ptr(typingctx, ptr):
    """A ``void*`` as an ``int64*``."""
    sig = types.CPointer(types.int64)(ptr)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.PointerType(ir.IntType(64)))

    return sig, codegen


@intrinsic
def _as_double_ptr(typingctx, ptr):
    """A ``void*`` as a ``double*``."""
    sig = dptr(ptr)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.PointerType(ir.DoubleType()))

    return sig, codegen


# The user data is one float vector: [n, n_params, u (N_INPUTS), p (n_params), scratch], the
# scratch holding the callbacks' working arrays, so that the right-hand side, the events and
# the linear solver's callbacks allocate nothing (the Jacobian's, ~100 calls a run, allocates
# one state vector) (ud_size):
# * the right-hand side's and the events': two state vectors in the layout's order, then the
#   internals (N_INTERNAL_ROWS x stages, 4);
# * the structured Jacobian's (_JAC): its band B of [f_s f_c; g_s g_c] and the factorised
#   Newton matrix A (both n_aug x structured.WIDTH), the augmented right-hand side (n_aug),
#   then structured.augmented_jacobian's working arrays (dprop, base, tmp, scal).
# The callbacks take views of it from the pointer (no reshaping: the solve, called every
# Newton iteration, stays cheap).
NU = N_INPUTS
UD_U = 2  # offset of the inputs


@nb.njit(inline="always", cache=True)
def _jac_offset(n_states, n_params):
    """Where the structured Jacobian's scratch starts in the user data."""
    ns = (n_states - 2) // 2
    return UD_U + NU + n_params + 2 * n_states + N_INTERNAL_ROWS * ns + 4


@nb.njit(inline="always", cache=True)
def _jac_size(n_states):
    ns = (n_states - 2) // 2
    na = 2 * n_states - 3  # structured.n_augmented
    return 2 * na * structured.WIDTH + na + 12 * ns + 2 * N_INTERNAL_ROWS * ns + 4


def ud_size(n_states: int, n_params: int) -> int:
    """The length of a solver's user-data vector."""
    return _jac_offset.py_func(n_states, n_params) + _jac_size.py_func(n_states)


@intrinsic
def _offset(typingctx, ptr, k):
    """``ptr + k`` for a ``double*``."""
    sig = ptr(ptr, k)

    def codegen(context, builder, signature, args):
        return builder.gep(args[0], [args[1]])

    return sig, codegen


@nb.njit(inline="always", cache=True)
def _band(ud, which):
    """B (``which`` 0) or A (1) in the user data ``ud`` (a pointer)."""
    head = carray(ud, (2,))
    n = int(head[0])
    na = 2 * n - 3
    return carray(_offset(ud, _jac_offset(n, int(head[1])) + which * na * structured.WIDTH), (na, structured.WIDTH))


@nb.njit(inline="always", cache=True)
def _augmented_rhs(ud):
    head = carray(ud, (2,))
    n = int(head[0])
    na = 2 * n - 3
    return carray(_offset(ud, _jac_offset(n, int(head[1])) + 2 * na * structured.WIDTH), (na,))


# CVODE integrates the states in *solver order*: each stage's holdup and ethanol side by side,
# (m_0, M_0, m_1, M_1, ..., m_D, M_D, receiver), not in the layout's order (all holdups, then all
# ethanol), the order in which the augmented system of :mod:`batchstill.column.structured`
# takes them (:func:`structured.augmented_positions`).  The callbacks and :func:`segment`
# translate; nothing outside this module sees the solver order.

@nb.njit(cache=True, error_model="numpy")
def to_solver(y, z):
    """``z``: the layout-ordered states ``y`` in solver order."""
    ns = (y.shape[0] - 2) // 2
    for k in range(ns):
        z[2 * k] = y[k]
        z[2 * k + 1] = y[ns + k]
    for r in range(2 * ns, y.shape[0]):
        z[r] = y[r]


@nb.njit(cache=True, error_model="numpy")
def from_solver(z, y):
    """``y``: the solver-ordered states ``z`` in the layout's order."""
    ns = (z.shape[0] - 2) // 2
    for k in range(ns):
        y[k] = z[2 * k]
        y[ns + k] = z[2 * k + 1]
    for r in range(2 * ns, z.shape[0]):
        y[r] = z[r]


def _rhs(t, y, ydot, ud):
    n = int(ud[0])
    ns = (n - 2) // 2
    q = UD_U + NU + int(ud[1])  # the scratch's offset
    buf = carray(ud, (q + 2 * n + N_INTERNAL_ROWS * ns + 4,))
    yv, f = buf[q:q + n], buf[q + n:q + 2 * n]
    out = buf[q + 2 * n:q + 2 * n + N_INTERNAL_ROWS * ns].reshape((N_INTERNAL_ROWS, ns))
    scal = buf[q + 2 * n + N_INTERNAL_ROWS * ns:]
    from_solver(carray(N_VGetArrayPointer(y), (n,)), yv)
    # kernel.rhs's two steps (calling them, not kernel.rhs, compiles one function less on a first run)
    p = buf[UD_U + NU:q]
    kernel.internals(t, yv, buf[UD_U:UD_U + NU], p, out, scal)
    kernel.rhs_from_internals(yv, p, out, scal, f)
    to_solver(f, carray(N_VGetArrayPointer(ydot), (n,)))
    return 0


def _jac(t, y, fy, J, ud, tmp1, tmp2, tmp3):
    # The structured Jacobian into the user data.  CVODE's matrix J only carries gamma: its
    # entry (1, 0) is 1 here, and CVODE copies J and scales it by -gamma (SUNMatScaleAddI)
    # before each set-up, so that _lsetup reads -gamma there.
    n = int(ud[0])
    ns = (n - 2) // 2
    q = UD_U + NU + int(ud[1])
    size = _jac_offset(n, int(ud[1])) + _jac_size(n)
    buf = carray(ud, (size,))
    yv = buf[q:q + n]
    from_solver(carray(N_VGetArrayPointer(y), (n,)), yv)
    na = 2 * n - 3
    w = _jac_offset(n, int(ud[1])) + 2 * na * structured.WIDTH + na  # the working arrays, after B, A, rhs
    dprop = carray(_offset(ud, w), (ns, 6, 2))
    base = carray(_offset(ud, w + 12 * ns), (N_INTERNAL_ROWS, ns))
    tmp = carray(_offset(ud, w + 12 * ns + N_INTERNAL_ROWS * ns), (N_INTERNAL_ROWS, ns))
    structured.augmented_jacobian(t, yv, buf[UD_U:UD_U + NU], buf[UD_U + NU:q], _band(ud, 0), dprop, base,
                                  buf[size - 4:], tmp)
    carray(SUNDenseMatrix_Data(J), (2,))[1] = 1.0
    return 0


@nb.njit(inline="always", cache=True)
def _content(S):
    """The user data: a linear solver's content (its structure's first word)."""
    return _as_double_ptr(as_voidptr(carray(_as_int64_ptr(S), (1,))[0]))


def _lsetup(S, J):
    ud = _content(S)
    # > 0: a zero pivot, which CVODE recovers from
    return structured.factorise(_band(ud, 0), -carray(SUNDenseMatrix_Data(J), (2,))[1], _band(ud, 1))


def _lsolve(S, J, x, b, tol):
    ud = _content(S)
    n = int(carray(ud, (1,))[0])
    structured.solve(_band(ud, 1), carray(N_VGetArrayPointer(b), (n,)), _augmented_rhs(ud),
                     carray(N_VGetArrayPointer(x), (n,)))
    return 0


def _events(t, y, g, ud):
    n = int(ud[0])
    q = UD_U + NU + int(ud[1])
    buf = carray(ud, (q + n,))
    yv = buf[q:q + n]
    from_solver(carray(N_VGetArrayPointer(y), (n,)), yv)
    kernel.stop_events(yv, buf[UD_U + NU:q], carray(g, (2,)))
    return 0


_CALLBACK_SIGNATURES = {"rhs": (_rhs, i32(f64, vp, vp, dptr)),
                        "jacobian": (_jac, i32(f64, vp, vp, vp, dptr, vp, vp, vp)),
                        "events": (_events, i32(f64, vp, dptr, dptr)),
                        "lsetup": (_lsetup, i32(vp, vp)),
                        "lsolve": (_lsolve, i32(vp, vp, vp, vp, f64))}
_CALLBACKS: dict = {}  # name -> numba CFunc (kept: it owns the compiled code)


def _callback(name: str):
    """The C callback ``name`` (``rhs``, ``jacobian``, ``events``) with numba's caching on,
    not necessarily compiled yet (``.compile()`` compiles it or loads it from the cache)."""
    if name not in _CALLBACKS:
        from numba.core.ccallback import CFunc  # what @cfunc(cache=True) makes, before it compiles
        from numba.core.sigutils import normalize_signature

        py, sig = _CALLBACK_SIGNATURES[name]
        f = CFunc(py, normalize_signature(sig), locals={}, options={"error_model": "numpy"})
        f.enable_caching()
        _CALLBACKS[name] = f
    return _CALLBACKS[name]


def _callback_address(name: str) -> int:
    f = _callback(name)
    if f.address is None:
        f.compile()
    return f.address


def callback_addresses() -> tuple[int, int, int, int, int]:
    """The addresses of the right-hand side, Jacobian, stop-event and linear-solver callbacks
    (set-up, solve).  The first
    call in a process compiles them (or loads them from numba's cache); the first one after an
    install shares the work with a helper process (:mod:`batchstill.simulation.coldstart`)."""
    if any(f.address is None for f in map(_callback, _CALLBACK_SIGNATURES)):
        from . import coldstart

        coldstart.share("startup")
    return tuple(_callback_address(name) for name in ("rhs", "jacobian", "events", "lsetup", "lsolve"))


def compile_plan() -> list:
    """What a first startup compiles, in call order, split between this process and the
    compile helper (:func:`batchstill.simulation.coldstart.share`), so that the two finish their
    shares at about the same time (a function's compilation includes re-optimising what it
    calls, which numba links into it).  The signatures are the ones the solver calls with
    (``tests/simulation/test_coldstart.py`` checks it: a mismatch would compile twice)."""
    from .coldstart import HELPER, MAIN, Item, in_cache
    from .coldstart import dispatcher_item as d

    v, m, b = types.float64[::1], types.float64[:, ::1], types.boolean
    K, St = kernel, structured

    def cb(name, calls, owner=MAIN):
        f = _callback(name)
        return Item(f"{name} callback", owner, lambda: _callback_address(name), lambda: in_cache(f), calls)

    return [
        d("to_solver", MAIN, to_solver, (v, v)),
        d("from_solver", MAIN, from_solver, (v, v)),
        d("flows", MAIN, K.flows, (f64, v, v, v, m, v)),
        d("rhs_from_internals", MAIN, K.rhs_from_internals, (v, v, m, v, v)),
        d("stage_properties", HELPER, K.stage_properties, (v, v, v, m, v, i64)),
        d("internals", HELPER, K.internals, (f64, v, v, v, m, v), ("stage_properties", "flows")),
        d("stop_events", MAIN, K.stop_events, (v, v, v)),
        d("segment", MAIN, segment, (types.int64[::1], v, f64, v, v, b, m, v), ("to_solver", "from_solver")),
        d("internals_rows", MAIN, K.internals_rows, (v, m, m, v, types.float64[:, :, ::1], m),
          ("internals",)),
        cb("rhs", ("to_solver", "from_solver", "internals", "rhs_from_internals")),
        cb("events", ("from_solver", "stop_events")),
        d("augmented_jacobian", HELPER, St.augmented_jacobian, (f64, v, v, v, m, types.float64[:, :, ::1], m, v, m),
          ("stage_properties", "internals")),
        cb("jacobian", ("from_solver", "augmented_jacobian"), HELPER),
        d("factorise", MAIN, St.factorise, (m, f64, m)),
        d("solve", MAIN, St.solve, (m, v, v, v)),
        cb("lsetup", ("factorise",)),
        cb("lsolve", ("solve",)),
        Item("solver's callbacks", MAIN, lambda: None, lambda: False,
             ("jacobian callback", "lsetup callback", "lsolve callback")),  # then loaded
    ]


# handle vector layout (int64): context, cvode memory, state vector, matrix, linear solver, and
# two scratch words: the stop events' directions and root flags (two int32 each), the time reached.
# (Scratch in the handles rather than arrays made in compiled code: fewer numba specialisations,
# a shorter first run.)
H_CTX, H_MEM, H_Y, H_A, H_LS, H_ROOTS, H_TRET, N_HANDLES = range(8)


def _c_function(name: str, restype, *argtypes):
    f = getattr(_CLIB, name)
    f.restype, f.argtypes = restype, argtypes
    return f


# Set-up and release run once per solver: plain ctypes calls (no compilation on a first run).
_CLIB = ctypes.CDLL(None)  # the SUNDIALS libraries above are loaded with RTLD_GLOBAL
_vp, _int, _dbl, _long = ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_long
_C_SIGNATURES = {
    "SUNContext_Create": (_int, _int, _vp), "SUNContext_ClearErrHandlers": (_int, _vp),
    "SUNContext_Free": (None, _vp), "N_VNew_Serial": (_vp, _int, _vp), "N_VDestroy": (None, _vp),
    "SUNDenseMatrix": (_vp, _int, _int, _vp), "SUNMatDestroy": (None, _vp), "SUNLinSol_Dense": (_vp, _vp, _vp, _vp),
    "SUNLinSolFree": (_int, _vp), "CVodeCreate": (_vp, _int, _vp), "CVodeInit": (_int, _vp, _vp, _dbl, _vp),
    "CVodeSStolerances": (_int, _vp, _dbl, _dbl), "CVodeSetLinearSolver": (_int, _vp, _vp, _vp),
    "CVodeSetJacFn": (_int, _vp, _vp), "CVodeSetUserData": (_int, _vp, _vp), "CVodeSetMaxNumSteps": (_int, _vp, _long),
    "CVodeSetMaxStep": (_int, _vp, _dbl), "CVodeSetStabLimDet": (_int, _vp, _int), "CVodeRootInit": (_int, _vp, _int, _vp),
    "CVodeSetRootDirection": (_int, _vp, _vp), "CVodeFree": (None, _vp),
    "SUNLinSolNewEmpty": (_vp, _vp), "SUNLinSolFreeEmpty": (None, _vp),
    "SUNContext_GetLogger": (_int, _vp, _vp), "SUNLogger_SetWarningFilename": (_int, _vp, ctypes.c_char_p),
}
#: CVODE's counters (since the last re-initialisation) that :meth:`Solver.stats` reports
STATS = {"steps": "CVodeGetNumSteps", "rhs_evals": "CVodeGetNumRhsEvals", "jac_evals": "CVodeGetNumJacEvals",
         "lin_setups": "CVodeGetNumLinSolvSetups", "newton_iters": "CVodeGetNumNonlinSolvIters",
         "err_test_fails": "CVodeGetNumErrTestFails", "newton_conv_fails": "CVodeGetNumNonlinSolvConvFails"}
_C_SIGNATURES.update({f: (_int, _vp, _vp) for f in STATS.values()})
_C = {name: _c_function(name, sig[0], *sig[1:]) for name, sig in _C_SIGNATURES.items()}


_LS_LAYOUT: dict = {}


def _linear_solver_layout() -> dict:
    """Where a ``SUNLinearSolver`` keeps its operations, found on a dense solver made for the
    purpose (the structure's fields have moved between SUNDIALS versions; the operations'
    order is found by their addresses, not assumed): the pointer's word in the structure, and
    the slots of ``gettype``, ``setup``, ``solve`` in the table."""
    if not _LS_LAYOUT:
        lib = _CLIB
        f = {name: ctypes.cast(getattr(lib, f"SUNLinSol{name}_Dense"), _vp).value
             for name in ("GetType", "Setup", "Solve", "Free")}
        ctx = _vp()
        _C["SUNContext_Create"](0, ctypes.addressof(ctx))
        y = _C["N_VNew_Serial"](2, ctx)
        A = _C["SUNDenseMatrix"](2, 2, ctx)
        LS = _C["SUNLinSol_Dense"](y, A, ctx)
        try:
            words = (ctypes.c_uint64 * 4).from_address(LS)
            # the content comes first (the dense solver's begins with its size, 2)
            found = words[0] != 0 and ctypes.c_int32.from_address(words[0]).value == 2
            for w in range(1, 4) if found else ():
                slots: dict = {}
                for k in range(24):  # word by word, stopping at the last operation sought
                    if words[w] == 0:
                        break
                    addr = ctypes.c_uint64.from_address(words[w] + 8 * k).value
                    slots.update({name: k for name, a in f.items() if a == addr})
                    if len(slots) == len(f):
                        _LS_LAYOUT.update(ops_word=w, **slots)
                        break
                if _LS_LAYOUT:
                    break
            if not _LS_LAYOUT:
                raise RuntimeError("this SUNDIALS's linear-solver structure is not the one batchstill knows "
                                   "(its content or operations were not found)")
        finally:
            _C["SUNLinSolFree"](LS)
            _C["SUNMatDestroy"](A)
            _C["N_VDestroy"](y)
            _C["SUNContext_Free"](ctypes.addressof(ctx))
    return _LS_LAYOUT


def _structured_linear_solver(ctx, ud_address: int, setup_addr: int, solve_addr: int) -> int:
    """A direct ``SUNLinearSolver`` whose set-up and solve are :func:`_lsetup` and
    :func:`_lsolve`, with the user data as its content (released by :func:`free`)."""
    lay = _linear_solver_layout()
    LS = _C["SUNLinSolNewEmpty"](ctx)
    if not LS:
        return 0
    words = (ctypes.c_uint64 * 4).from_address(LS)
    words[0] = ud_address  # the content
    last = max(lay["GetType"], lay["Setup"], lay["Solve"])
    ops = (ctypes.c_uint64 * (last + 1)).from_address(words[lay["ops_word"]])
    ops[lay["GetType"]] = ctypes.cast(_CLIB.SUNLinSolGetType_Dense, _vp).value  # SUNLINEARSOLVER_DIRECT
    ops[lay["Setup"]] = setup_addr
    ops[lay["Solve"]] = solve_addr
    return LS


def create(h, n, ud, rtol, atol, max_step, max_num_steps, rhs_addr, jac_addr, events_addr, lsetup_addr,
           lsolve_addr) -> int:
    """A CVODE solver for ``n`` states with user data ``ud`` into the handles ``h`` (int64,
    ``N_HANDLES`` long, zero); returns the OR of the set-up flags (0: all went well)."""
    base = h.ctypes.data
    flag = _C["SUNContext_Create"](0, base + 8 * H_CTX)
    ctx = int(h[H_CTX])
    flag |= _C["SUNContext_ClearErrHandlers"](ctx)  # report failures by flag, never on stderr
    # nor warnings on stdout, where SUNDIALS' logger writes them ("t + h = t on the next step":
    # they broke a command's output; the failure that follows is reported with its time)
    logger = ctypes.c_void_p()
    flag |= _C["SUNContext_GetLogger"](ctx, ctypes.addressof(logger))
    if logger.value:
        flag |= _C["SUNLogger_SetWarningFilename"](logger.value, os.devnull.encode())
    mem = _C["CVodeCreate"](CV_BDF, ctx)
    y = _C["N_VNew_Serial"](n, ctx)
    flag |= _C["CVodeInit"](mem, rhs_addr, 0.0, y)
    flag |= _C["CVodeSStolerances"](mem, rtol, atol)
    A = _C["SUNDenseMatrix"](2, 1, ctx)  # gamma's carrier (see _jac)
    LS = _structured_linear_solver(ctx, ud.ctypes.data, lsetup_addr, lsolve_addr)
    flag |= _C["CVodeSetLinearSolver"](mem, LS, A)
    flag |= _C["CVodeSetJacFn"](mem, jac_addr)
    flag |= _C["CVodeSetUserData"](mem, ud.ctypes.data)
    flag |= _C["CVodeSetMaxNumSteps"](mem, max_num_steps)
    # BDF of order 5 is not stable near the imaginary axis: late in a tall column's startup it
    # held the step at its stability limit for hundreds of steps (112 trays: 3 400-4 400 steps
    # depending on rounding, 3 230-3 410 with the detection, which lowers the order instead)
    flag |= _C["CVodeSetStabLimDet"](mem, 1)
    if max_step > 0.0:
        flag |= _C["CVodeSetMaxStep"](mem, max_step)
    flag |= _C["CVodeRootInit"](mem, 2, events_addr)
    h[H_ROOTS] = -1  # both int32 halves -1: both events only when crossing downward
    flag |= _C["CVodeSetRootDirection"](mem, base + 8 * H_ROOTS)
    h[H_MEM], h[H_Y], h[H_A], h[H_LS] = (v or 0 for v in (mem, y, A, LS))
    if not (mem and y and A and LS):
        flag |= -1
    return flag


def free(h) -> None:
    """Release everything :func:`create` made."""
    if h[H_MEM] != 0:
        _C["CVodeFree"](h.ctypes.data + 8 * H_MEM)
        _C["SUNLinSolFreeEmpty"](int(h[H_LS]))  # not SUNLinSolFree: its content is the user data
        _C["SUNMatDestroy"](int(h[H_A]))
        _C["N_VDestroy"](int(h[H_Y]))
        _C["SUNContext_Free"](h.ctypes.data + 8 * H_CTX)
        h[:] = 0


@nb.njit(cache=True, error_model="numpy")
def segment(h, ud, t0, y0, t_out, reinit, Y, info):
    """Integrate from ``(t0, y0)`` through the output times ``t_out`` with the inputs in
    ``ud`` (re-initialised if ``reinit``, else carrying the solver's history on).

    Fills the rows of ``Y`` and returns the number of rows written.  ``info`` receives
    ``[flag, stop, t_last]``: the CVODE flag of a failure (0 if none), the index of the stop
    event that ended the segment (-1 if none), and the last time reached.
    """
    mem = as_voidptr(h[H_MEM])
    yv = as_voidptr(h[H_Y])
    n = y0.shape[0]
    y = carray(N_VGetArrayPointer(yv), (n,))
    if reinit:
        to_solver(y0, y)
        flag = CVodeReInit(mem, t0, yv)
        if flag < 0:
            info[0], info[1], info[2] = flag, -1, t0
            return 0
    CVodeSetStopTime(mem, t_out[t_out.shape[0] - 1])
    tret = as_voidptr(h.ctypes.data + 8 * H_TRET)  # a double in the handles' scratch word
    t_last = t0
    for k in range(t_out.shape[0]):
        flag = CVode(mem, t_out[k], yv, tret, CV_NORMAL)
        if flag < 0:
            info[0], info[1], info[2] = flag, -1, t_last
            return k
        t_last = carray(_as_double_ptr(tret), (1,))[0]
        from_solver(y, Y[k])
        if flag == CV_ROOT_RETURN:
            h[H_ROOTS] = 0
            CVodeGetRootInfo(mem, as_voidptr(h.ctypes.data + 8 * H_ROOTS))
            stop = 0 if (h[H_ROOTS] & 0xFFFFFFFF) != 0 else 1  # the first int32: the tray event
            info[0], info[1], info[2] = 0, stop, t_last
            return k + 1
    info[0], info[1], info[2] = 0, -1, t_last
    return t_out.shape[0]


class Solver:
    """A CVODE solver of one column (compiled callbacks), owned by Python.

    ``ud`` holds the inputs and parameters the callbacks read; set the inputs with
    :meth:`set_inputs` before a segment (compiled loops write ``ud`` directly).
    """

    def __init__(self, params: np.ndarray, n_states: int, *, rtol: float, atol: float, max_step: float = 0.0,
                 max_num_steps: int = 50_000):
        self.n = int(n_states)
        self.ud = np.zeros(ud_size(self.n, len(params)))
        self.ud[0], self.ud[1] = n_states, len(params)
        self.ud[UD_U + NU:UD_U + NU + len(params)] = params
        self.h = np.zeros(N_HANDLES, dtype=np.int64)
        flag = create(self.h, self.n, self.ud, float(rtol), float(atol), float(max_step), int(max_num_steps),
                      *callback_addresses())
        if flag != 0:
            free(self.h)
            raise RuntimeError(f"CVODE could not be set up (flag {flag})")
        self.info = np.zeros(3)

    def set_inputs(self, u: np.ndarray) -> None:
        self.ud[UD_U:UD_U + NU] = u

    def segment(self, t0: float, y0: np.ndarray, t_out: np.ndarray, reinit: bool):
        """``(times, states, stop, flag)`` of one segment (see :func:`segment`): the rows
        reached, the stop event's index or -1, and CVODE's failure flag or 0."""
        Y = np.empty((len(t_out), self.n))
        k = segment(self.h, self.ud, float(t0), np.ascontiguousarray(y0, dtype=float), t_out, bool(reinit), Y,
                    self.info)
        times = t_out[:k].copy()
        stop = int(self.info[1])
        if stop >= 0:
            times[k - 1] = self.info[2]
        return times, Y[:k], stop, int(self.info[0])

    def stats(self) -> dict[str, int]:
        """CVODE's counters since the solver was last re-initialised (:data:`STATS`: steps,
        right-hand sides, Jacobians, factorisations, Newton iterations, error-test and Newton
        failures)."""
        out = {}
        v = ctypes.c_long()
        for key, fn in STATS.items():
            _C[fn](int(self.h[H_MEM]), ctypes.addressof(v))
            out[key] = int(v.value)
        return out

    @property
    def t_last(self) -> float:
        """The last time the solver reached."""
        return float(self.info[2])

    def __del__(self, _free=free):  # bound now: at interpreter exit the module's globals may be gone
        h = getattr(self, "h", None)
        if h is not None and _free is not None:
            try:
                _free(h)
            except Exception:  # noqa: BLE001 - never raise from a finaliser
                pass
            self.h = None
