"""The context a claim is evaluated in: a Table 1 and the paper's other printed inputs.

:func:`evaluate_all` and :func:`evaluate` build a :class:`Context` from the given
:class:`invpend.PendulumParams` ("Table 1"; default as printed) and evaluate the claims in it.
Computations that several parts of the paper share (the models, the placed gains, the design plant,
Table 1's consistency) are methods of the context; a computation that one part alone uses is a function
of a context in that part's module (``claims/*.py``). Both are memoised on the context object
(:func:`memoised`), so they live exactly as long as one evaluation: nothing tied to Table 1 is cached at
module level, and a perturbed Table 1 reaches every claim that depends on it. A counterfactual's
context (:meth:`Context.with_counterfactual`) starts with the entries its change cannot reach.

What reads nothing of the context's Table 1 is shared by every evaluation of one process instead
(:func:`shared`: a bounded memo of :data:`SHARED_SIZE` results): Table 3 and the compensation on the
virtual rig (:data:`invpend.rig.TRUE_PARAMS` with Table 2's printed gains), Figure 6
(:func:`invpend.analysis.section7.figure6_experiment` takes Table 1 as printed; of the context it reads the
sampling period) and the structure of the printed A, B. Each is keyed by every argument it is given
(an array by its bits, the sampling period, the laws, the rig's options), so a changed Table 2,
sampling period or printed matrix still reaches it, and what it returns is made read-only. The
symbolic checks of the equations keep their SymPy results likewise (:func:`.core.symbolic_memo`):
they read no number at all.
"""

from __future__ import annotations

import dataclasses
import functools
import re
import types

import numpy as np

from invpend.plant import paper
from invpend.plant.derivation import state_matrices_function
from invpend.control.design import PlacementError, place_gains
from invpend.analysis.estimation import table1_consistency
from invpend.plant.model import linear_model
from invpend.plant.numerics import UnstableStep
from invpend.plant.params import PendulumParams
from invpend.course.replication.core import NOT_COMPUTABLE, Counterfactual, NotComputable, Outcome, Result, claims, claim
from invpend.control.table2_inverse import InfeasibleFit, design_plant

__all__ = ["Context", "INPUTS", "ESTIMATED", "memoised", "shared", "array_key", "array_from_key", "printed_digits",
           "not_computable", "evaluate_in", "evaluate_all", "evaluate", "evaluate_changed", "evaluate_counterfactual"]

INPUTS = ("table2", "printed_matrices", "K1", "zeta", "slips", "dead_zone", "gains", "sampling_periods", "delay",
          "unknowns", "stacked", "mu_model", "pole_scales", "gain_halfunit", "fig6_reference", "observer_scale")
"""Names of the printed (or assumed) inputs a counterfactual may replace, besides Table 1:

table2 (list of Table2Case), printed_matrices ((A, B)), K1 and zeta (the identification loop of
Table 1), slips (dict claim id -> SymPy term added to the printed side of an equation), dead_zone
(width [V] of the section-7 model), gains (dict case -> K for the Table 3 model instead of the
re-placed ones), sampling_periods (list of rows as paper.sampling_periods()), delay (computation delay
in samples, for the sampling claims), unknowns (the quantities procedure ①-⑤ must identify), stacked
(dict name -> stacked value / Table 1's, method (a)), mu_model ("independent" or "back-emf": how μ
varies with G), pole_scales (the section-6 sweep of the pole pattern), gain_halfunit (half a unit of the
gains' last printed digit, 0.005), fig6_reference ("virtual rig" or "simulation": what Fig. 6's
simulation is compared with), observer_scale (the observer's poles as a multiple of the closed loop's, 3)."""

ESTIMATED = ("J", "eps", "M", "mu", "G")
"""The Table 1 values the paper estimated (and printed rounded); m, L are measured as used, g is the paper's."""


def memoised(fun):
    """Memoise ``fun(ctx, *args)``, a Context method or a function of a context, on the context object (per
    evaluation, never per process).

    Each entry keeps the names of the inputs its computation read, through every memoised computation it called
    (each adds what its own entry read): :meth:`Context.with_counterfactual` hands an entry on to the new context
    when the counterfactual changed neither Table 1 nor any of them.
    """
    name = f"{fun.__module__}.{fun.__qualname__}"

    @functools.wraps(fun)
    def wrapper(ctx, *args):
        key = (name, args)
        if key not in ctx._memo:
            reads = set()
            ctx._reading.append(reads)
            try:
                value = fun(ctx, *args)
            finally:
                ctx._reading.pop()
            ctx._memo[key] = (value, frozenset(reads))
        value, reads = ctx._memo[key]
        for enclosing in ctx._reading:
            enclosing |= reads
        return value

    return wrapper


class _Inputs(dict):
    """A context's inputs: each name looked up is noted for the memoised computations running (:func:`memoised`)."""

    def __init__(self, inputs, reading: list):
        super().__init__(inputs)
        self._reading = reading

    def _note(self, name):
        for reads in self._reading:
            reads.add(name)

    def get(self, name, default=None):
        self._note(name)
        return super().get(name, default)

    def __getitem__(self, name):
        self._note(name)
        return super().__getitem__(name)

    def __contains__(self, name):
        self._note(name)
        return super().__contains__(name)


_FIELDS = tuple(f.name for f in dataclasses.fields(PendulumParams))


class _NotedTable1(PendulumParams):
    """A context's Table 1 that notes each value read, as ``"table1.<name>"``, for the memoised computations and
    the claim running (:func:`_memo`, :func:`_run`). A copy made by :meth:`replace` is a plain PendulumParams that
    notes nothing: it reads (and notes) only the values it keeps, and what it was given is not Table 1's."""

    def __getattribute__(self, name):
        if name in _FIELDS:
            for reads in object.__getattribute__(self, "__dict__").get("_reading", ()):
                reads.add("table1." + name)
        return object.__getattribute__(self, name)

    def replace(self, **changes) -> PendulumParams:
        return PendulumParams(**{f: changes[f] if f in changes else getattr(self, f) for f in _FIELDS})

    def __repr__(self):
        return repr(self.replace())


def _noted(table1: PendulumParams, reading: list) -> _NotedTable1:
    noted = object.__new__(_NotedTable1)
    noted.__dict__.update({f: getattr(table1, f) for f in _FIELDS}, _reading=reading)
    return noted


SHARED_SIZE = 16
"""Results the process-level memo :func:`shared` keeps (the least recently used goes first)."""


@functools.lru_cache(maxsize=SHARED_SIZE)
def shared(experiment, *key):
    """``experiment(*key)``, computed once per process for equal keys and made read-only (:func:`_read_only`).

    Only for experiments that read nothing of a context but their arguments (see the module's docstring).
    """
    return _read_only(experiment(*key))


def _read_only(obj):
    """``obj`` made read-only for sharing: arrays write=False, dicts read-only mappings, lists tuples, and so
    each field of a dataclass (the experiments' results are frozen dataclasses); of other objects (the control
    laws in a run's options) the arrays they hold."""
    if isinstance(obj, np.ndarray):
        obj.setflags(write=False)
        return obj
    if isinstance(obj, (dict, types.MappingProxyType)):
        return types.MappingProxyType({k: _read_only(v) for k, v in obj.items()})
    if type(obj) in (list, tuple):
        return tuple(_read_only(v) for v in obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            frozen = _read_only(value)
            if frozen is not value:  # a frozen dataclass's field is set the way its own __init__ sets it
                object.__setattr__(obj, f.name, frozen)
    elif hasattr(obj, "__dict__") and not isinstance(obj, (type, types.ModuleType, types.FunctionType)):
        for value in vars(obj).values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
    return obj


def array_key(values) -> tuple:
    """A float array (gains, a printed matrix) as a key of :func:`shared` that tells apart any two arrays that
    differ in one bit: (shape, float64 bytes).

    ``values`` is array_like of floats.
    """
    a = np.asarray(values, dtype=float)
    return a.shape, a.tobytes()


def array_from_key(key) -> np.ndarray:
    """The (read-only) array of an :func:`array_key`.

    ``key`` is what :func:`array_key` returned.
    """
    shape, data = key
    return np.frombuffer(data, dtype=float).reshape(shape)


class Context:
    """Table 1 and the printed inputs one evaluation of the registry works on.

    Parameters
    ----------
    table1 : PendulumParams, optional
        "Table 1" (default :func:`invpend.plant.paper.table1`, as printed).
    inputs : dict, optional
        Replacements of other printed inputs, keyed by a name of :data:`INPUTS`.

    Raises
    ------
    TypeError
        If ``table1`` is not a PendulumParams.
    ValueError
        If ``inputs`` names an unknown input.
    """

    def __init__(self, table1=None, inputs=None):
        if table1 is not None and not isinstance(table1, PendulumParams):
            raise TypeError(f"table1 must be a PendulumParams, got {type(table1).__name__}")
        inputs = dict(inputs or {})
        unknown = sorted(set(inputs) - set(INPUTS))
        if unknown:
            raise ValueError(f"inputs must be named from {INPUTS}, got {unknown}")
        self._reading = []  # the read-sets of the memoised computations running, innermost last
        self._table1 = paper.table1() if table1 is None else table1.replace() if isinstance(table1, _NotedTable1) else table1
        self.table1 = _noted(self._table1, self._reading)
        """Table 1 as given; each value read is noted like an input (``"table1.eps"``)."""
        self.inputs = _Inputs(inputs, self._reading)
        self._memo = {}

    def with_counterfactual(self, cf: Counterfactual) -> "Context":
        """A new context with the counterfactual's changes applied to this one.

        It starts with this context's memoised results that the change cannot reach: all of them that read
        none of the inputs the counterfactual replaced, if it leaves Table 1 as it is (the same object).

        ``cf`` is the claim's :class:`~invpend.course.replication.core.Counterfactual`.
        """
        t1 = cf.table1(self._table1) if cf.table1 is not None else self._table1
        inputs = {**self.inputs, **(cf.inputs(self) if cf.inputs is not None else {})}
        new = type(self)(t1, inputs)
        if t1 is self._table1:
            changed = {n for n in inputs if dict.get(inputs, n) is not dict.get(self.inputs, n)}
            new._memo = {key: entry for key, entry in self._memo.items() if not entry[1] & changed}
        return new

    # ------------------------------------------------------------------ printed inputs

    def input(self, name, default=None):
        """The evaluation's input ``name`` (one of the replaced printed inputs), else ``default``."""
        return self.inputs.get(name, default)

    def table2(self) -> list:
        """Table 2 as this context reads it (the printed one unless an input replaces it)."""
        return self.inputs.get("table2") or paper.table2()

    def case(self, case: int):
        """The :class:`~invpend.plant.paper.Table2Case` of ``case`` (1-3)."""
        return self.table2()[case - 1]

    def K1(self) -> float:
        """The position gain K1 [V/m] of the identification loop (Table 1's unless an input replaces it)."""
        return float(self.inputs.get("K1", paper.table1_value("K1")))

    def zeta(self) -> float:
        """The damping ratio ζ of Table 1 (unless an input replaces it)."""
        return float(self.inputs.get("zeta", paper.table1_value("zeta")))

    # ------------------------------------------------------------------ models

    @memoised
    def model(self):
        """(A, B) of eqs. (23)-(24) for this context's Table 1, read-only."""
        return _read_only(tuple(linear_model(self.table1)))

    @memoised
    def printed_model(self):
        """(A, B) as printed in section 5 (unless an input replaces them), read-only."""
        A, B = self.inputs.get("printed_matrices") or paper.printed_matrices()
        return _read_only((np.array(A, dtype=float), np.array(B, dtype=float)))

    @memoised
    def printed_delta_model(self):
        """Table 1 through (23)-(24) exactly as printed (printed Δ)."""
        return _read_only(tuple(state_matrices_function("printed")(self.table1)))

    @memoised
    def design(self):
        """The reconstructed design plant (invpend.control.table2_inverse.design_plant) for this Table 1 and Table 2."""
        try:
            return design_plant(self.table1, self.table2())
        except ValueError as exc:
            raise NotComputable(f"no design plant (table2.design_plant) for this Table 1: {exc}") from exc

    @memoised
    def placed(self, case: int, plant: str):
        """Gains placed by design.place_gains for a Table 2 case on one plant."""
        A, B = {"table1": self.model, "printed": self.printed_model, "printed_delta": self.printed_delta_model,
                "design": lambda: (self.design().A, self.design().B)}[plant]()
        try:
            K = place_gains(A, B, self.case(case).poles)
        except ValueError as exc:
            names = {"table1": "Table 1's plant", "printed": "the printed A, B", "printed_delta": "Table 1 with the printed Δ",
                     "design": "the design plant"}
            raise NotComputable(f"case {case}'s poles cannot be placed on {names[plant]}: {exc}") from exc
        return _read_only(K)

    # ------------------------------------------------------------------ rounding

    @memoised
    def rounding(self) -> dict:
        """Relative half-unit of the last printed digit of each estimated Table 1 value (and ζ, K1)."""
        out = {}
        for r in paper.table1_rows():
            if r["symbol"] in ESTIMATED + ("zeta", "K1"):
                decimals, exponent = printed_digits(r["value_printed"])
                out[r["symbol"]] = 0.5 * 10.0 ** (-decimals + exponent) / abs(float(r["value_si"]))
        return out

    # ------------------------------------------------------------------ section 5

    @memoised
    def consistency(self) -> dict:
        """Table 1's checks against itself: :func:`invpend.analysis.estimation.table1_consistency` (NotComputable
        where it is not defined)."""
        try:
            return table1_consistency(self.table1, self.K1(), self.zeta())
        except ValueError as exc:
            raise NotComputable(f"Table 1's consistency checks are not defined for this Table 1 "
                                f"(estimation.table1_consistency: {exc}; (33) needs μ > 0)") from exc


def printed_digits(text: str) -> tuple:
    """(mantissa decimals, exponent) of a printed Table 1 value such as '0.831 × 10^-3'.

    ``text`` is the value as Table 1 prints it.
    """
    m = re.match(r"\s*([-+]?\d+(?:\.(\d+))?)\s*(?:×\s*10\^([-+]?\d+))?", text)
    if not m:
        raise ValueError(f"cannot read the printed value {text!r}")
    return len(m.group(2) or ""), int(m.group(3) or 0)


def not_computable(reason: str) -> Result:
    """The result of a claim that cannot be computed for the context's inputs (status :data:`NOT_COMPUTABLE`).

    ``reason`` says why, for the report.
    """
    reason = " ".join(str(reason).split())
    return Result(NOT_COMPUTABLE, f"not computable: {reason}", (f"Not computable for these inputs: {reason}.",),
                  values={"reason": reason})


NOT_COMPUTABLE_ERRORS = (NotComputable, PlacementError, InfeasibleFit, UnstableStep)
"""What a check (or a figure) may raise when its computation cannot be carried out for the inputs: NotComputable,
and the numerical refusals of the package it calls (design.PlacementError: a plant not controllable in floating
point, or poles not placed; table2.InfeasibleFit: no feasible fit; numerics.UnstableStep: a plant too stiff for
the simulation's fixed RK4 step). Anything else is an error of the check."""


def _run(claim_obj, ctx, raise_errors):
    reads = set()  # what the claim read, through every memoised computation it used (see _memo)
    ctx._reading.append(reads)
    try:
        return Outcome(claim_obj, claim_obj.evaluate(ctx), reads=frozenset(reads))
    except NOT_COMPUTABLE_ERRORS as exc:
        return Outcome(claim_obj, not_computable(str(exc)), reads=frozenset(reads))
    except Exception as exc:  # noqa: BLE001 - reported, and the CLI exits non-zero
        if raise_errors:
            raise
        return Outcome(claim_obj, None, f"{type(exc).__name__}: {exc}", reads=frozenset(reads))
    finally:
        ctx._reading.pop()


def evaluate_in(ctx: Context, raise_errors: bool = True) -> list:
    """Evaluate every claim in a given context (its memoised computations are then reused, e.g. by figures).

    ``ctx`` is the :class:`Context`; with ``raise_errors`` a claim that raises stops the evaluation, else
    its outcome records the error.
    """
    return [_run(c, ctx, raise_errors) for c in claims()]


def evaluate_all(table1=None, *, inputs=None, raise_errors: bool = True) -> list:
    """Evaluate every claim with ``table1`` as Table 1 (default: as printed).

    Parameters
    ----------
    table1 : PendulumParams, optional
        The parameter set taken as Table 1.
    inputs : dict, optional
        Other printed inputs replaced (names in :data:`INPUTS`).
    raise_errors : bool
        If True a check that raises propagates; if False the outcome records the error
        (status ``"error"``) and evaluation goes on (what the CLI does).

    Returns
    -------
    list of Outcome
        In report order; each has ``id``, ``status``, ``kind`` and ``result``.
    """
    return evaluate_in(Context(table1, inputs), raise_errors)


def evaluate_changed(outcomes, table1, base=None) -> list:
    """The outcomes with ``table1`` as Table 1, evaluating again only the claims that read a value in which it
    differs from ``base`` (the Table 1 of ``outcomes``; default as printed).

    A check is a deterministic function of what it reads: a claim whose evaluation in ``outcomes`` read none of
    the changed values (:attr:`.core.Outcome.reads`, e.g. ``"table1.eps"``) computes the same with any of them,
    and keeps its outcome. An outcome that does not say what it read is evaluated again.

    Parameters
    ----------
    outcomes : list of Outcome
        An evaluation of the registry (:func:`evaluate_all`) with ``base`` as Table 1 and the printed inputs.
    table1 : PendulumParams
        The Table 1 to evaluate with.
    base : PendulumParams, optional
        The Table 1 ``outcomes`` were evaluated with (default :func:`invpend.plant.paper.table1`).

    Returns
    -------
    list of Outcome
        In the order of ``outcomes``.

    Raises
    ------
    TypeError
        If ``table1`` or ``base`` is not a PendulumParams.
    """
    base = paper.table1() if base is None else base
    for name, value in (("table1", table1), ("base", base)):
        if not isinstance(value, PendulumParams):
            raise TypeError(f"{name} must be a PendulumParams, got {type(value).__name__}")
    changed = {"table1." + f for f in _FIELDS if getattr(table1, f) != getattr(base, f)}
    ctx = Context(table1)
    return [_run(o.claim, ctx, True) if o.reads is None or o.reads & changed else o for o in outcomes]


def evaluate(claim_id: str, table1=None, *, inputs=None) -> Outcome:
    """Evaluate one claim by id with ``table1`` as Table 1 (default: as printed); see :func:`evaluate_all`.

    ``claim_id`` is the claim's id, ``inputs`` the printed inputs replaced (as :class:`Context`).
    """
    return _run(claim(claim_id), Context(table1, inputs), True)


def evaluate_counterfactual(claim_id: str, table1=None) -> tuple:
    """(outcome as given, outcome under the claim's counterfactual) for one claim.

    ``claim_id`` is the claim's id and ``table1`` the Table 1 both evaluations start from (default as
    printed).

    Raises
    ------
    ValueError
        If the claim declares no counterfactual.
    """
    c = claim(claim_id)
    if c.counterfactual is None:
        raise ValueError(f"claim {claim_id!r} declares no counterfactual")
    ctx = Context(table1)
    return _run(c, ctx, True), _run(c, ctx.with_counterfactual(c.counterfactual), True)
