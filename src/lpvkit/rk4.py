"""The one classical Runge–Kutta ("ODE4") step of every compiled loop, and the binding of kernels into loops.

Every compiled integration of lpvkit (the generic ``rk4`` of a System, the guided descent loop and the
open-loop flight loop) advances its state with `rk4_step`, written once here. A loop template calls
``rk4_step(...)``; `bind` compiles the template with two compiled hooks as its globals:

* ``rhs(x, u, w, *model, out)``: the derivative ẋ = f(x, u, w) into ``out``; ``model``: the literal
  tuple of the model's run-time arguments, () for a system's scalar kernel ``f_point(x, u, w, out)``,
* ``inputs(t, x, source, u, w)``: the inputs u, w at stage time t [s] and stage state x, written in
  place (``source``: whatever the hook reads them from; `hold` leaves them unchanged).

The loop sets u, w at (t, x) before the step; the step evaluates ``inputs`` at t + dt/2 (twice, at
each of the two mid-point stage states) and at t + dt. `bind` splices the step's statements into the
loop's syntax tree in place of the call, so the arithmetic compiles as if written in each loop: a
called or numba-inlined step would cost reference counting of its arrays every step (about a fifth of
a descent's speed).

Kernels become compile-time globals of a template instead of arguments, so numba can cache the
compiled code on disk. numba checks only the template's own file for changes, not the callees it
inlines, so the cache name (`cache_name`) carries a digest of every source file whose compiled
functions the bound function reaches (`source_files`) and of the constants they name: a changed callee
anywhere, a changed constant or a regenerated model kernel never loads stale code.
"""

from __future__ import annotations

import ast
import copy
import hashlib
import inspect
import textwrap
import types
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np

import lpvkit.numba_cache  # noqa: F401  (before the decorators below: numba keeps their code per import closure)

Dispatcher = numba.core.registry.CPUDispatcher
_BOUND: dict[tuple, Dispatcher] = {}

rhs = None  # bound per loop: rhs(x, u, w, *model, out)
inputs = None  # bound per loop: inputs(t, x, source, u, w)


def _identity(kernel: Callable) -> str:
    """A stable name of a compiled kernel: its module (generated kernels carry a digest) and qualname.

    Parameters
    ----------
    kernel : numba dispatcher or function
        The kernel.

    Returns
    -------
    str
        ``module.qualname`` of the kernel's Python function.
    """
    function = getattr(kernel, "py_func", kernel)
    return f"{function.__module__}.{function.__qualname__}"


def _code_names(code: types.CodeType) -> set[str]:
    """The global and attribute names a code object and its nested code objects use."""
    names = set(code.co_names)
    for constant in code.co_consts:
        if isinstance(constant, types.CodeType):
            names |= _code_names(constant)
    return names


def _constant(value) -> str | None:
    """A process-independent text of a constant numba freezes into compiled code, or None for anything else."""
    if isinstance(value, np.ndarray):
        return f"{value.dtype.str}{value.shape}{hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()}"
    if isinstance(value, (tuple, set, frozenset)):
        texts = [_constant(v) for v in value]
        if None in texts:
            return None
        return f"({', '.join(texts)})" if isinstance(value, tuple) else f"{{{', '.join(sorted(texts))}}}"
    if isinstance(value, (bool, int, float, complex, str, bytes, np.generic)):
        return repr(value)
    return None


def _reached(function: types.FunctionType) -> tuple[list[types.FunctionType], list[str]]:
    """The Python functions of the compiled functions ``function`` names (as globals or module attributes),
    and the texts of the constants it names."""
    names = _code_names(function.__code__)
    callees, constants = [], []
    for name in sorted(names):
        value = function.__globals__.get(name)
        if isinstance(value, types.ModuleType):
            candidates = [(attr, getattr(value, attr, None)) for attr in sorted(names)]
        else:
            candidates = [(name, value)]
        for attr, candidate in candidates:
            if isinstance(candidate, numba.core.dispatcher.Dispatcher):
                callees.append(candidate.py_func)
            elif (text := _constant(candidate)) is not None:
                label = name if attr == name else f"{name}.{attr}"
                constants.append(f"{label}={text}")
    return callees, constants


def _closure(function: Callable) -> tuple[list[Path], list[str]]:
    """The source files of ``function`` and of every compiled function it reaches, and the constants they name."""
    seen, files, constants = set(), set(), set()
    pending = [getattr(function, "py_func", function)]
    while pending:
        current = pending.pop()
        if id(current) in seen:
            continue
        seen.add(id(current))
        path = Path(current.__code__.co_filename)
        if path.is_file():  # not "<string>" (code without a file is never cached on disk)
            files.add(path.resolve())
        callees, named = _reached(current)
        constants.update(f"{current.__module__}:{text}" for text in named)
        pending.extend(callees)
    return sorted(files), sorted(constants)


def source_files(function: Callable) -> list[Path]:
    """The source files of ``function`` and of every compiled function it reaches, directly or through others.

    Parameters
    ----------
    function : numba dispatcher or function
        The function whose compiled code would contain its callees'.

    Returns
    -------
    list of Path
        The files, sorted.
    """
    return _closure(function)[0]


def cache_name(template: types.FunctionType, kernels: dict[str, Callable], error_model: str = "python") -> str:
    """The name a bound template compiles under: its name and a digest of the kernels' names and all it reaches.

    The digest covers the source of every compiled function the bound template reaches and the values
    of the constants they name (numba freezes both into the compiled code).

    Parameters
    ----------
    template : function
        A plain Python function whose globals ``kernels`` replace.
    kernels : dict of str to numba dispatcher
        The compiled functions bound as globals, by global name.
    error_model : str
        numba's error model of the compiled function ("python" or "numpy").

    Returns
    -------
    str
        ``<template name>__<16 hex digits>``; the digest changes with any reached source file.
    """
    return _cache_name(_with_globals(template, kernels, template.__name__), template, kernels, error_model)


def _cache_name(function: types.FunctionType, template: types.FunctionType, kernels: dict[str, Callable],
                error_model: str) -> str:
    """`cache_name` of the already bound (and spliced) ``function`` of ``template``."""
    files, constants = _closure(function)
    digest = hashlib.sha256(repr((_identity(template), sorted((k, _identity(v)) for k, v in kernels.items()), error_model,
                                  constants)).encode())
    for path in files:
        digest.update(path.read_bytes())
    return f"{template.__name__}__{digest.hexdigest()[:16]}"


def _with_globals(template: types.FunctionType, kernels: dict[str, Callable], name: str) -> types.FunctionType:
    """A copy of ``template`` named ``name`` whose globals are the template's with ``kernels`` over them,
    each ``rk4_step(...)`` statement in it replaced by the step's statements (`_splice`)."""
    namespace = dict(template.__globals__)
    namespace.update(kernels)
    code = template.__code__
    if "rk4_step" in code.co_names:
        code = _splice(template)
        namespace.update(stage=stage, combine=combine)
    function = types.FunctionType(code, namespace, name, template.__defaults__, template.__closure__)
    function.__qualname__ = name
    return function


def _function_tree(function: types.FunctionType) -> ast.FunctionDef:
    """The syntax tree of a module-level function, at its line numbers in its file."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
    ast.increment_lineno(tree, function.__code__.co_firstlineno - 1)
    return tree.body[0]


class _Substitute(ast.NodeTransformer):
    """Replace the step's parameter names by the caller's argument expressions; splat literal tuples after ``*``."""

    def __init__(self, arguments: dict[str, ast.expr]):
        self.arguments = arguments

    def visit_Name(self, node: ast.Name) -> ast.expr:
        if node.id in self.arguments:
            return copy.deepcopy(self.arguments[node.id])
        return node

    def visit_Call(self, node: ast.Call) -> ast.Call:
        self.generic_visit(node)
        args = []
        for arg in node.args:
            if isinstance(arg, ast.Starred) and isinstance(arg.value, ast.Tuple):
                args.extend(arg.value.elts)
            else:
                args.append(arg)
        node.args = args
        return node


def _splice(template: types.FunctionType) -> types.CodeType:
    """The code of ``template`` with each statement ``rk4_step(t, dt, x, u, w, model, source, k1, k2, k3, k4,
    tmp, out)`` replaced by the body of `rk4_step`, its parameters renamed to the call's arguments.

    The step's arithmetic then sits in the loop's own compiled body, as if written there: no call and no
    reference counting of its arrays per step, which an inlined or called function would cost."""
    step = _function_tree(rk4_step)
    parameters = [a.arg for a in step.args.args]
    body = [statement for statement in step.body if not (isinstance(statement, ast.Expr) and isinstance(statement.value, ast.Constant))]

    class Splice(ast.NodeTransformer):
        def visit_Expr(self, node: ast.Expr):
            call = node.value
            if isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id == "rk4_step":
                if len(call.args) != len(parameters) or call.keywords:
                    raise TypeError(f"{template.__qualname__}: rk4_step takes the {len(parameters)} arguments {', '.join(parameters)}")
                statements = [_Substitute(dict(zip(parameters, call.args))).visit(copy.deepcopy(s)) for s in body]
                for part in (n for statement in statements for n in ast.walk(statement)):
                    if hasattr(part, "lineno"):
                        part.lineno = part.end_lineno = node.lineno  # errors point at the rk4_step line
                return statements
            return node

    tree = Splice().visit(_function_tree(template))
    tree.decorator_list = []
    module = ast.fix_missing_locations(ast.Module(body=[tree], type_ignores=[]))
    code = compile(module, template.__code__.co_filename, "exec")
    return next(c for c in code.co_consts if isinstance(c, types.CodeType) and c.co_name == template.__name__)


def bind(template: types.FunctionType, *, cache: bool = True, error_model: str = "python", **kernels: Callable) -> Dispatcher:
    """Compile ``template`` with the given compiled kernels as its globals (once per process, and on disk).

    Parameters
    ----------
    template : function
        A plain Python function that calls the kernels through module globals (placeholders set to None).
    cache : bool
        Cache the compiled function on disk; False for kernels without a stable name (user closures).
    error_model : str
        numba's error model ("python": division by zero raises; "numpy": it gives inf or nan).
    **kernels : numba dispatcher
        The compiled functions to bind, by the global name the template uses.

    Returns
    -------
    numba dispatcher
        The compiled function, the same object for the same template, kernels and options.
    """
    key = (template, cache, error_model, tuple(sorted(kernels.items(), key=lambda item: item[0])))
    if key not in _BOUND:
        function = _with_globals(template, kernels, template.__name__)  # spliced once
        if cache:  # the name numba caches under on disk
            function.__name__ = function.__qualname__ = _cache_name(function, template, kernels, error_model)
        _BOUND[key] = numba.njit(cache=cache, error_model=error_model)(function)
    return _BOUND[key]


@numba.njit(cache=True, inline="always")
def stage(x: np.ndarray, a: float, k: np.ndarray, out: np.ndarray) -> None:
    """out = x + a·k (one RK4 stage state).

    Parameters
    ----------
    x : ndarray, shape (n_x,)
        The state at the step's start.
    a : float
        The stage's fraction of the step times dt [s] (dt/2 or dt).
    k : ndarray, shape (n_x,)
        The previous stage's derivative.
    out : ndarray, shape (n_x,)
        Receives the stage state.
    """
    for j in range(x.size):
        out[j] = x[j] + a * k[j]


@numba.njit(cache=True, inline="always")
def combine(x: np.ndarray, dt: float, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray, out: np.ndarray) -> None:
    """out = x + dt/6 (k1 + 2 k2 + 2 k3 + k4) (the RK4 update).

    Parameters
    ----------
    x : ndarray, shape (n_x,)
        The state at the step's start.
    dt : float
        Step size [s].
    k1, k2, k3, k4 : ndarray, shape (n_x,)
        The four stage derivatives.
    out : ndarray, shape (n_x,)
        Receives the state at the step's end.
    """
    c = dt / 6.0
    for j in range(x.size):
        out[j] = x[j] + c * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@numba.njit(cache=True)
def rk4_scratch(n_x: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The step's scratch: k1, k2, k3, k4 and the stage state.

    Parameters
    ----------
    n_x : int
        Number of states.

    Returns
    -------
    tuple of ndarray
        Five uninitialized arrays of n_x entries.
    """
    return np.empty(n_x), np.empty(n_x), np.empty(n_x), np.empty(n_x), np.empty(n_x)


@numba.njit(cache=True, inline="always")
def hold(t: float, x: np.ndarray, source, u: np.ndarray, w: np.ndarray) -> None:
    """The inputs hook of inputs held over the step: leaves u, w as they are.

    Parameters
    ----------
    t : float
        Stage time [s] (unused).
    x : ndarray, shape (n_x,)
        Stage state (unused).
    source : any
        The step's input source (unused).
    u : ndarray, shape (n_u,)
        Inputs, left unchanged.
    w : ndarray, shape (n_w,)
        Disturbances, left unchanged.
    """


def rk4_step(t, dt, x, u, w, model, source, k1, k2, k3, k4, tmp, out):
    """One RK4 step of dt [s] from time t [s]: out = x advanced, u and w holding the inputs at (t, x) on entry.

    Not called: a template that `bind` compiles has each statement ``rk4_step(...)`` replaced by these
    statements, the parameters renamed to the call's arguments, with the template's bound ``rhs`` and
    ``inputs`` hooks. Pass names or cheap pure expressions: an argument is evaluated at each use.

    Parameters
    ----------
    t : float
        Time at the step's start [s].
    dt : float
        Step size [s].
    x : ndarray, shape (n_x,)
        State at t.
    u : ndarray, shape (n_u,)
        Inputs at (t, x); the ``inputs`` hook overwrites them at the stage times.
    w : ndarray, shape (n_w,)
        Disturbances at (t, x), like ``u``.
    model : tuple
        The run-time arguments of the ``rhs`` hook after x, u, w (a literal tuple; () for a system's
        ``f_point``).
    source : any
        What the ``inputs`` hook reads the inputs from.
    k1, k2, k3, k4, tmp : ndarray, shape (n_x,)
        Scratch (`rk4_scratch`): the stage derivatives and the stage state.
    out : ndarray, shape (n_x,)
        Receives the state at t + dt.
    """
    rhs(x, u, w, *model, k1)
    stage(x, 0.5 * dt, k1, tmp)
    inputs(t + 0.5 * dt, tmp, source, u, w)
    rhs(tmp, u, w, *model, k2)
    stage(x, 0.5 * dt, k2, tmp)
    inputs(t + 0.5 * dt, tmp, source, u, w)
    rhs(tmp, u, w, *model, k3)
    stage(x, dt, k3, tmp)
    inputs(t + dt, tmp, source, u, w)
    rhs(tmp, u, w, *model, k4)
    combine(x, dt, k1, k2, k3, k4, out)


__all__ = ["bind", "cache_name", "combine", "hold", "rk4_scratch", "rk4_step", "source_files", "stage"]
