"""roaguard: proved region-of-attraction certificates for polynomial closed-loop models, and
the flight monitor that checks them.

Coordinates: a model's field is written in shifted coordinates ``x = x_phys - trim``, in
the model's units; trims, validity boxes and the states given to the monitor are physical.
A certificate claims that the ellipsoid ``{x'Nx <= beta}`` lies inside ``{V <= gamma}``,
which lies in the region of attraction of the polynomial model (see the repository's
README, "What a certificate means").

Every computation is done by roaguard's Rust library, the same code the ``roaguard`` command
line runs: the options, checks and error messages are the command line's.
"""

from __future__ import annotations

import enum
import json
import os
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Generic, List, NamedTuple, Optional, Sequence, Tuple, TypeVar, Union

import numpy as np

from . import _roaguard
from ._errors import CertificateError, InputError, NotCertifiedError, RoaguardError
from ._sympy import expressions_from_sympy, poly_from_terms

__version__ = _roaguard.__version__

__all__ = [
    "Model",
    "Options",
    "Certificate",
    "Monitor",
    "MonitorSet",
    "Check",
    "Checks",
    "Verdict",
    "BoundResult",
    "VerifyReport",
    "certify",
    "bound",
    "builtin_models",
    "RoaguardError",
    "InputError",
    "CertificateError",
    "NotCertifiedError",
]

PathLike = Union[str, "os.PathLike[str]"]
ShapeLike = Union[None, str, Sequence[Sequence[float]], np.ndarray]


T = TypeVar("T")


class _Native(Generic[T]):
    """A read-only attribute read from the wrapped native object (``self._native``)."""

    def __init__(self, attr: str, doc: str):
        self.attr = attr
        self.__doc__ = doc

    def __get__(self, obj: Any, owner: Any = None) -> T:
        if obj is None:
            return self  # type: ignore[return-value]
        return getattr(obj._native, self.attr)


class _States:
    """The state names and units of a model or certificate (``self._native``)."""

    _native: Any

    @property
    def states(self) -> List[str]:
        """State names, in order."""
        return list(self._native.states)

    @property
    def units(self) -> List[str]:
        """State units, in order (``"1"`` for dimensionless states)."""
        return list(self._native.units)


def builtin_models() -> List[str]:
    """The names of the built-in models (the GTM models also take ``NAME@SPEED``)."""
    return list(_roaguard.builtin_names())


def _toml_string(s: str) -> str:
    return json.dumps(s)


def _toml_float(v: float) -> str:
    v = float(v)
    if not np.isfinite(v):
        raise InputError(f"every number must be finite, got {v}")
    return repr(v)


class Model(_States):
    """A closed-loop polynomial model ``xdot = f(x)`` at a trim.

    Build one with :meth:`builtin`, :meth:`load` (a model file), :meth:`from_toml`
    (model-file text), :meth:`from_expressions` (strings in the model file's expression
    syntax) or :meth:`from_sympy`.
    """

    def __init__(self, native: "_roaguard.Model"):
        self._native = native

    # -- construction -------------------------------------------------------------------
    @classmethod
    def builtin(cls, name: str) -> "Model":
        """A built-in model by name (``gtm-sp-cubic``, ``f18-baseline``, ``gtm-design@140``)."""
        return cls(_roaguard.Model.builtin(name))

    @classmethod
    def load(cls, path: PathLike) -> "Model":
        """A model file (TOML, ``docs/model-file.md``), or a built-in model's name."""
        return cls(_roaguard.Model.load(os.fspath(path)))

    @classmethod
    def from_toml(cls, text: str, source: str = "<string>") -> "Model":
        """A model from model-file text; ``source`` names it in error messages."""
        return cls(_roaguard.Model.from_toml(text, source))

    @classmethod
    def from_expressions(
        cls,
        states: Sequence[str],
        f: Sequence[str],
        *,
        trim: Optional[Sequence[float]] = None,
        box: Optional[Sequence[Tuple[float, float]]] = None,
        name: str = "python-model",
        units: Optional[Sequence[str]] = None,
        shapes: Optional[Dict[str, Any]] = None,
        parameters: Optional[Dict[str, float]] = None,
        description: str = "",
    ) -> "Model":
        """A model from one expression string per state, in the model file's syntax
        (``"x1 + (x1^2 - 1)*x2"``, shifted coordinates).

        ``trim`` and ``box`` (``[(lo, hi), ...]``) are physical; ``shapes`` maps names to
        ``N`` matrices (or diagonals), the first the default; without shapes the default is
        ``N = diag(2 / (hi - lo))^2`` over the box (beta 1 touches its narrowest side), or
        the identity without a box.
        """
        states = [str(s) for s in states]
        n = len(states)
        if len(f) != n:
            raise InputError(
                f"the field has {len(f)} components, the model has {n} states ({', '.join(states)})"
            )
        trim = [0.0] * n if trim is None else [float(t) for t in trim]
        if len(trim) != n:
            raise InputError(f"trim has {len(trim)} values, the model has {n} states")
        units = ["1"] * n if units is None else list(units)
        if len(units) != n:
            raise InputError(f"units has {len(units)} entries, the model has {n} states")
        if box is not None:
            box = [(float(lo), float(hi)) for lo, hi in box]
            if len(box) != n:
                raise InputError(f"box has {len(box)} intervals, the model has {n} states")
        lines = ["format = 1", f"name = {_toml_string(name)}"]
        if description:
            lines.append(f"description = {_toml_string(description)}")
        if parameters:
            lines.append("[parameters]")
            lines += [f"{k} = {_toml_float(v)}" for k, v in parameters.items()]
        for k, s in enumerate(states):
            lines += ["", "[[states]]", f"name = {_toml_string(s)}"]
            lines.append(f"unit = {_toml_string(units[k])}")
            lines.append(f"trim = {_toml_float(trim[k])}")
            if box is not None:
                lo, hi = box[k]
                lines.append(f"valid = [{_toml_float(lo)}, {_toml_float(hi)}]")
        lines += ["", "[dynamics]"]
        lines += [f"{s} = {_toml_string(str(e))}" for s, e in zip(states, f)]
        if not shapes:
            if box is not None:
                diag = [(2.0 / (hi - lo)) ** 2 if hi > lo else 1.0 for lo, hi in box]
                shapes = {"box": diag}
            else:
                shapes = {"I": [1.0] * n}
        for sname, m in shapes.items():
            a = np.asarray(m, dtype=float)
            lines += ["", "[[shapes]]", f"name = {_toml_string(sname)}"]
            if a.ndim == 1:
                lines.append("diag = [" + ", ".join(_toml_float(v) for v in a) + "]")
            else:
                rows = ["[" + ", ".join(_toml_float(v) for v in r) + "]" for r in a]
                lines.append("matrix = [" + ", ".join(rows) + "]")
        return cls.from_toml("\n".join(lines) + "\n", source=f"<model {name}>")

    @classmethod
    def from_sympy(
        cls,
        states: Sequence[Any],
        f: Sequence[Any],
        *,
        trim: Optional[Sequence[float]] = None,
        box: Optional[Sequence[Tuple[float, float]]] = None,
        name: str = "sympy-model",
        units: Optional[Sequence[str]] = None,
        shapes: Optional[Dict[str, Any]] = None,
        physical: bool = False,
        description: str = "",
    ) -> "Model":
        """A model from SymPy: ``states`` are symbols, ``f`` one polynomial expression per
        state.

        By default ``f`` is in shifted coordinates (each symbol is the deviation from trim,
        as in a model file). With ``physical=True`` it is in physical coordinates: it is
        expanded about ``trim``, where it must vanish. Expressions must be polynomials in the
        states with numeric coefficients; anything else (``sin``, ``1/x``, free parameters)
        is an :class:`InputError` naming the component and the term.
        """
        exprs = expressions_from_sympy(states, f, trim=trim, physical=physical)
        names = [str(s) for s in states]
        return cls.from_expressions(
            names,
            exprs,
            trim=trim,
            box=box,
            name=name,
            units=units,
            shapes=shapes,
            description=description,
        )

    # -- data ---------------------------------------------------------------------------
    name = _Native[str]("name", "The model's name (part of the fingerprint, written into certificates).")

    description = _Native[str]("description", "One line about the model.")

    @property
    def n(self) -> int:
        """The number of states."""
        return len(self._native.states)

    trim = _Native[np.ndarray]("trim", "The trim, physical units.")

    box = _Native[Optional[Tuple[np.ndarray, np.ndarray]]](
        "box", "The validity box ``(lo, hi)``, physical units, or ``None``."
    )

    fingerprint = _Native[int](
        "fingerprint",
        "The model fingerprint certificates are bound to (``roaguard models`` prints it in hex).",
    )

    degree = _Native[int]("degree", "The highest degree of the field.")

    @property
    def shapes(self) -> Dict[str, np.ndarray]:
        """The shapes ``{name: N}`` (shifted coordinates, model units), the default first."""
        return dict(self._native.shapes())

    def linearization(self) -> np.ndarray:
        """``A = df/dx`` at trim."""
        return self._native.linearization()

    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.linearization())

    def field_terms(self) -> List[List[Tuple[float, Tuple[int, ...]]]]:
        """Each component's terms ``(coefficient, exponents)``, shifted coordinates."""
        return [[(c, tuple(e)) for c, e in comp] for comp in self._native.field_terms()]

    def to_sympy(self, symbols: Optional[Sequence[Any]] = None) -> List[Any]:
        """The field as SymPy expressions in the states (shifted coordinates)."""
        import sympy

        syms = list(symbols) if symbols is not None else sympy.symbols(self.states)
        if not isinstance(syms, (list, tuple)):
            syms = [syms]
        return [poly_from_terms(comp, syms) for comp in self._native.field_terms()]

    def to_toml(self) -> str:
        """The model as model-file text."""
        return self._native.to_toml()

    def field(self, x: Sequence[float]) -> np.ndarray:
        """``f(x)`` at a deviation ``x`` from trim."""
        return self._native.field(np.asarray(x, dtype=float))

    def simulate(
        self, x0: Sequence[float], t_end: float = 20.0, *, deviation: bool = False
    ) -> Tuple[np.ndarray, np.ndarray]:
        """Integrates one upset from ``x0`` (physical units; a deviation from trim with
        ``deviation=True``): ``(t, X)``, ``X`` in physical units, a row per step."""
        t, x, _ = self._native.simulate(np.asarray(x0, dtype=float), float(t_end), deviation)
        return t, x

    def returns_to_trim(
        self, x0: Sequence[float], t_end: float = 60.0, *, deviation: bool = False
    ) -> Optional[bool]:
        """Whether the upset from ``x0`` converges to trim within ``t_end`` (``None``:
        undecided)."""
        _, _, outcome = self._native.simulate(np.asarray(x0, dtype=float), float(t_end), deviation)
        return {"converged": True, "diverged": False, "blowup": False}.get(outcome)

    def __repr__(self) -> str:
        return self._native.__repr__()


def _native_shape(shape: ShapeLike) -> Any:
    if shape is None or isinstance(shape, str):
        return shape
    a = np.asarray(shape, dtype=float)
    if a.ndim != 2:
        raise InputError(
            f"shape must be a name, a spec string or an n x n matrix, got an array of shape {a.shape}"
        )
    return a.tolist()


class Options:
    """The certifier's options: roaguard's one options type (``RoaOptions`` in Rust),
    validated there. Keywords are its fields, plus ``degree`` (``D`` runs degrees 2, 4,
    ..., D, as ``--degree``) and ``solver`` (a dict of solver settings)::

        Options(degree=6, max_iterations=200, level_search="bisection",
                solver={"backend": "clarabel"})

    ``Options().as_dict()`` lists every field with its default.
    """

    def __init__(self, **overrides: Any):
        self._overrides = dict(overrides)
        self._full = json.loads(_roaguard.options(json.dumps(self._overrides)))

    def as_dict(self) -> Dict[str, Any]:
        """Every option, defaults filled in."""
        return json.loads(json.dumps(self._full))

    def overrides(self) -> Dict[str, Any]:
        return dict(self._overrides)

    def __getattr__(self, name: str) -> Any:
        full = self.__dict__.get("_full", {})
        if name in full:
            return full[name]
        raise AttributeError(f"no option {name!r} (options: {', '.join(sorted(full))})")

    def __repr__(self) -> str:
        body = ", ".join(f"{k}={v!r}" for k, v in self._overrides.items())
        return f"Options({body})"


def _print_progress(event: Dict[str, Any]) -> None:
    kind = event["event"]
    if kind == "started":
        msg = (
            f"largest SOS program: Gram block <= {event['max_gram']}, <= {event['max_rows']} "
            f"equality rows; starting at degree {event['degree']}"
        )
    elif kind == "iteration":
        msg = (
            f"degree {event['degree']} iteration {event['iteration']:>2}: beta = {event['beta']:.5f} "
            f"(best {event['best_beta']:.5f}), {event['sdps']} SDPs, {event['seconds']:.2f} s"
        )
    else:
        msg = f"checkpoint: {event['path']} (beta {event['beta']:.5f})"
    print(msg, file=sys.stderr, flush=True)


def certify(
    model: Model,
    shape: ShapeLike = None,
    *,
    options: Optional[Options] = None,
    out: Optional[PathLike] = None,
    progress: Union[bool, Callable[[Dict[str, Any]], None]] = True,
    **option_overrides: Any,
) -> "Certificate":
    """Certifies ``model``'s region of attraction, as ``roaguard certify`` does.

    ``shape`` is a shape name of the model, a spec (``"diag:1,2"``, ``"radii:0.1,0.5"``,
    ``"matrix:a,b;c,d"``, ``"file:PATH"``) or an ``n x n`` matrix; default the model's first.
    Options come as an :class:`Options` or as keywords (``degree=6``, ``max_iterations``,
    ...). ``progress=True`` prints a line per iteration on stderr, ``False`` nothing, a
    callable receives each event as a dict. With ``out`` the file holds the best
    certificate so far during the run. Ctrl-C stops the run after the current iteration and
    returns the best certificate so far (``interrupted`` is then true).

    Raises :class:`InputError` for bad input (before any SDP is solved) and
    :class:`NotCertifiedError` when nothing passed the post-solve check.
    """
    if options is not None and option_overrides:
        merged = options.overrides()
        merged.update(option_overrides)
        options = Options(**merged)
    elif options is None:
        options = Options(**option_overrides)
    callback = _print_progress if progress is True else (progress or None)
    native = _roaguard.certify(
        model._native,
        _native_shape(shape),
        json.dumps(options.overrides()),
        None if out is None else os.fspath(out),
        callback,
    )
    return Certificate(native, model=model)


@dataclass
class BoundResult:
    """A Monte Carlo upper bound on beta (``roaguard bound``): ``beta_mc`` is ``p(x_div)``
    of the best state found that does not return to trim (``None``: every state tried
    returned)."""

    beta_mc: Optional[float]
    x_div_deviation: Optional[np.ndarray]
    x_div_physical: Optional[np.ndarray]
    sims: int
    raw: Dict[str, Any] = field(repr=False)


def _bound_printer() -> Callable[[int, Optional[float]], None]:
    import time

    state = {"t": time.monotonic(), "beta": None}

    def show(sims: int, beta: Optional[float]) -> None:
        now = time.monotonic()
        if beta != state["beta"] or now - state["t"] > 2.0:
            shown = "none found yet" if beta is None else f"{beta:.5f}"
            print(f"Monte Carlo: {sims} simulations, bound {shown}", file=sys.stderr, flush=True)
            state.update(t=now, beta=beta)

    return show


def bound(
    model: Model,
    shape: ShapeLike = None,
    *,
    sims: int = 10_000,
    seed: int = 1,
    progress: Union[bool, Callable[[int, Optional[float]], None]] = True,
) -> BoundResult:
    """The Monte Carlo upper bound on beta for ``shape`` (as ``roaguard bound``).

    ``progress=True`` prints the bound as it improves (stderr), a callable receives
    ``(sims, beta)`` after each batch. Ctrl-C ends the search early; what was found is
    still an upper bound.
    """
    callback = _bound_printer() if progress is True else (progress or None)
    raw = json.loads(_roaguard.bound(model._native, _native_shape(shape), int(sims), int(seed), callback))
    arr = lambda v: None if v is None else np.asarray(v, dtype=float)  # noqa: E731
    return BoundResult(
        beta_mc=raw.get("beta_mc"),
        x_div_deviation=arr(raw.get("x_div_deviation")),
        x_div_physical=arr(raw.get("x_div_physical")),
        sims=int(raw.get("sims", sims)),
        raw=raw,
    )


@dataclass
class VerifyReport:
    """The exact proof of a certificate (``roaguard verify``); true when ``verified``."""

    verified: bool
    fingerprint_matches: bool
    binding: List[str]
    conditions: List[Dict[str, Any]]
    seconds: float
    raw: Dict[str, Any] = field(repr=False)

    def __bool__(self) -> bool:
        return self.verified


class Certificate(_States):
    """A region-of-attraction certificate: ``V``, its level ``gamma``, the shape ``N`` and
    its level ``beta``, bound to one model. :func:`certify` returns one; :meth:`load` reads
    a file written by Python or by the command line."""

    def __init__(self, native: "_roaguard.Certificate", model: Optional[Model] = None):
        self._native = native
        self._model = model

    @classmethod
    def load(cls, path: PathLike) -> "Certificate":
        """Reads a certificate file."""
        path = os.fspath(path)
        try:
            with open(path, "rb") as fh:
                data = fh.read()
        except OSError as e:
            raise OSError(f"{path}: cannot read: {e.strerror}") from e
        try:
            return cls(_roaguard.Certificate.from_bytes(data))
        except CertificateError as e:
            raise CertificateError(f"{path}: {e}") from None

    @classmethod
    def from_bytes(cls, data: bytes) -> "Certificate":
        return cls(_roaguard.Certificate.from_bytes(bytes(data)))

    def to_bytes(self) -> bytes:
        return bytes(self._native.to_bytes())

    def save(self, path: PathLike) -> None:
        """Writes the file (atomically: a reader never sees half a file)."""
        self._native.save(os.fspath(path))

    # -- claims -------------------------------------------------------------------------
    beta = _Native[float]("beta", "The certified level of ``p(x) = x'Nx``.")

    gamma = _Native[float]("gamma", "The certified level of V.")

    degree = _Native[int]("degree", "The degree of V.")

    model_name = _Native[str]("model_name", "The name of the model the certificate is for.")

    trim = _Native[np.ndarray]("trim", "The trim, physical units.")

    transform = _Native[np.ndarray]("transform", "``T``: V is written in ``z = T (x_phys - trim)``.")

    shape = _Native[np.ndarray]("shape", "``N`` (shifted coordinates, model units).")

    box = _Native[Optional[Tuple[np.ndarray, np.ndarray]]](
        "box", "The validity box ``(lo, hi)``, physical units, or ``None``."
    )

    fingerprint = _Native[int]("fingerprint", "The model fingerprint recomputed from the file.")

    digest = _Native[int](
        "digest", "The certificate digest to pin the monitor to (``roaguard verify`` prints it)."
    )

    interrupted = _Native[bool](
        "interrupted", "Whether Ctrl-C stopped the run (this is then its best certificate so far)."
    )

    @property
    def margins(self) -> Dict[str, Dict[str, float]]:
        """The post-solve margins: per condition, the smallest Gram eigenvalue and the
        largest coefficient residual."""
        return {k: {"min_eig": e, "max_residual": r} for k, e, r in self._native.margins()}

    @property
    def report(self) -> Optional[Dict[str, Any]]:
        """The certify report (options, history, why each degree stopped, timings) when
        this certificate was just computed."""
        text = self._native.report_json
        return None if text is None else json.loads(text)

    @property
    def history(self) -> List[Dict[str, Any]]:
        """One record per V-s iteration (degree, iteration, beta, best_beta, gamma, step
        times, SDPs), when this certificate was just computed."""
        rep = self.report
        return [] if rep is None else list(rep.get("history", []))

    def v_arrays(self) -> Tuple[np.ndarray, np.ndarray]:
        """V as coefficient arrays in ``z = T x``: ``(exponents[m, n], coefficients[m])``."""
        terms = self._native.v_terms()
        exps = np.array([e for _, e in terms], dtype=np.int64).reshape(len(terms), len(self.states))
        coeffs = np.array([c for c, _ in terms], dtype=float)
        return exps, coeffs

    def V(self, symbols: Optional[Sequence[Any]] = None, *, scaled: bool = False) -> Any:
        """V as a SymPy expression in the states' deviations from trim (``scaled=True``: in
        ``z = T x``, symbols ``z0, z1, ...``)."""
        import sympy

        n = len(self.states)
        if scaled:
            syms = list(symbols) if symbols is not None else list(sympy.symbols(f"z0:{n}"))
            return poly_from_terms(self._native.v_terms(), syms)
        xs = list(symbols) if symbols is not None else list(sympy.symbols(self.states))
        t = self.transform
        z = [sum(sympy.Float(float(t[i, j])) * xs[j] for j in range(n)) for i in range(n)]
        v = poly_from_terms(self._native.v_terms(), z)
        return sympy.expand(v)

    def evaluate_v(self, states: np.ndarray) -> np.ndarray:
        """V at physical states (rows), in floating point (the monitor's ``v_ratio`` times
        gamma is the certified evaluation)."""
        x = np.atleast_2d(np.asarray(states, dtype=float)) - self.trim
        z = x @ self.transform.T
        exps, coeffs = self.v_arrays()
        return np.prod(z[:, None, :] ** exps[None, :, :], axis=2) @ coeffs

    # -- proof, monitor, pictures --------------------------------------------------------
    def _model_for(self, model: Optional[Model]) -> Model:
        if model is not None:
            return model
        if self._model is not None:
            return self._model
        try:
            return Model.builtin(self.model_name)
        except InputError:
            raise InputError(
                f"the certificate names model '{self.model_name}', which is not built in: pass model=..."
            ) from None

    def verify(self, model: Optional[Model] = None) -> VerifyReport:
        """Proves the certificate in exact arithmetic from the file and ``model`` alone (the
        model it was certified with, or the built-in model it names), as ``roaguard
        verify``: the binding to the model first, then every SOS condition."""
        m = self._model_for(model)
        raw = json.loads(_roaguard.verify(self._native, m._native))
        return VerifyReport(
            verified=bool(raw["verified"]),
            fingerprint_matches=bool(raw["fingerprint_matches"]),
            binding=list(raw.get("binding", [])),
            conditions=list(raw.get("conditions", [])),
            seconds=float(raw.get("wall_s", 0.0)),
            raw=raw,
        )

    def monitor(self, *, pinned: bool = True) -> "Monitor":
        """The flight monitor for this certificate, bound to its model's fingerprint and
        (``pinned``) to this file's digest."""
        if pinned:
            return Monitor(self, fingerprint=self.fingerprint, digest=self.digest)
        return Monitor(self, unverified=True)

    def plot(self, model: Optional[Model] = None, **kwargs: Any) -> Any:
        """The slice through trim as a matplotlib figure (see :func:`roaguard.plotting.plot_slice`)."""
        from .plotting import plot_slice

        return plot_slice(self, self._model_for(model), **kwargs)

    def plot_history(self, **kwargs: Any) -> Any:
        """The convergence history (best beta per iteration, by degree) as a matplotlib figure."""
        from .plotting import plot_history

        return plot_history(self, **kwargs)

    def svg(self, path: PathLike, model: Optional[Model] = None, beta_upper: Optional[float] = None) -> str:
        """Writes ``roaguard plot``'s SVG slice figure to ``path`` and returns its text (for
        ``IPython.display.SVG``)."""
        _roaguard.slice_svg(self._native, self._model_for(model)._native, os.fspath(path), beta_upper)
        with open(path, encoding="utf-8") as fh:
            return fh.read()

    def __repr__(self) -> str:
        flag = ", interrupted" if self.interrupted else ""
        return (
            f"Certificate(model '{self.model_name}', degree {self.degree}, beta {self.beta:.6g}, "
            f"gamma {self.gamma:.6g}{flag})"
        )


class Verdict(enum.IntEnum):
    """The monitor's verdicts, with the C ABI's codes."""

    INVALID = 0
    INSIDE = 1
    OUTSIDE = 2
    OUT_OF_VALIDITY = 3


class Check(NamedTuple):
    """One state's verdict, with ``V/gamma`` and ``x'Nx/beta`` as computed."""

    verdict: Verdict
    v_ratio: float
    p_ratio: float


class Checks(NamedTuple):
    """Verdict codes (``Verdict`` values) and ratios for many states."""

    verdict: np.ndarray
    v_ratio: np.ndarray
    p_ratio: np.ndarray


class Monitor:
    """The flight monitor (``roaguard-monitor``, the code the Rust and C APIs run) for one
    certificate: a :class:`Certificate`, the file's bytes or its path.

    With ``fingerprint`` and ``digest`` the file must be bound to that model and be the
    very file ``verify`` proved (how flight software loads it). ``unverified=True`` loads it
    without the digest, trusting its claims unchecked (a tool's view; an edited file loads).
    """

    def __init__(
        self,
        source: Union[Certificate, bytes, PathLike],
        fingerprint: Optional[int] = None,
        digest: Optional[int] = None,
        *,
        unverified: bool = False,
    ):
        if isinstance(source, Certificate):
            source = source._native
        elif isinstance(source, (bytearray, memoryview)):
            source = bytes(source)
        elif not isinstance(source, bytes):
            source = os.fspath(source)
        self._native = _roaguard.Monitor(source, fingerprint, digest, unverified)

    dim = _Native[int]("dim", "The number of states.")

    gamma = _Native[float]("gamma", "The certified level of V.")

    beta = _Native[float]("beta", "The certified level of ``p(x) = x'Nx``.")

    leaves_box = _Native[bool](
        "leaves_box",
        "Whether the certified set provably reaches outside the validity box (a point of "
        "``x'Nx <= beta`` lies outside it): there the claim is about the polynomial model only.",
    )

    model_kind = _Native[str](
        "model_kind",
        "What the certificate is about: ``\"polynomial\"`` (a polynomial model) or "
        "``\"exact-equations\"`` (the model's own equations, inside the validity box).",
    )

    def error_bound(self, f32: bool = False) -> float:
        """The rounding-error bound on V charged by the double (or single) precision check."""
        return self._native.error_bound(f32)

    def check(self, x: Sequence[float], *, f32: bool = False, allow_invalid: bool = False) -> Check:
        """One physical state. NaN, infinite or wrong-length input raises
        :class:`InputError`, unless ``allow_invalid`` (then ``Verdict.INVALID``, as flight
        software sees it)."""
        code, v, p = self._native.check(np.ascontiguousarray(x, dtype=float).ravel(), f32, allow_invalid)
        return Check(Verdict(code), v, p)

    def check_many(self, states: np.ndarray, *, f32: bool = False, allow_invalid: bool = False) -> Checks:
        """Every row of ``states`` (physical units)."""
        a = np.ascontiguousarray(states, dtype=float)
        if a.ndim != 2:
            raise InputError(f"states must be a 2-D array (one state per row), got shape {a.shape}")
        codes, v, p = self._native.check_many(a, f32, allow_invalid)
        return Checks(codes, v, p)

    def __repr__(self) -> str:
        return self._native.__repr__()


class MonitorSet:
    """A certificate set (a sweep's ``.set`` file, by bytes or path) in the flight monitor:
    each check uses the certificate of the cell its scheduling variables are in.

    With ``digest`` (the set digest ``roaguard verify FILE.set`` prints) the file must be
    the one ``verify`` proved, as flight software loads it; ``unverified=True`` trusts
    every entry unchecked (a tool's view; an edited entry loads).
    """

    def __init__(
        self,
        source: Union[bytes, PathLike],
        digest: Optional[int] = None,
        *,
        unverified: bool = False,
    ):
        if isinstance(source, (bytearray, memoryview)):
            source = bytes(source)
        elif not isinstance(source, bytes):
            source = os.fspath(source)
        self._native = _roaguard.MonitorSet(source, digest, unverified)

    dims = _Native[int]("dims", "The number of scheduling variables.")

    pinned = _Native[bool]("pinned", "Whether the set was loaded pinned to its digest.")

    def __len__(self) -> int:
        return len(self._native)

    def check(self, s: Sequence[float], x: Sequence[float], *, f32: bool = False) -> Check:
        """The verdict at the scheduling point ``s`` (trim speed, then the second variable)
        for the physical state ``x``; ``Verdict.OUT_OF_VALIDITY`` outside every cell."""
        code, v, p = self._native.check([float(a) for a in s], [float(a) for a in x], f32)
        return Check(Verdict(code), v, p)

    def __repr__(self) -> str:
        return self._native.__repr__()
