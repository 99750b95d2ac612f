"""SymPy expressions to the model file's expression syntax, and back."""

from __future__ import annotations

from typing import Any, List, Optional, Sequence, Tuple

from ._errors import InputError


def _term_string(coeff: float, exps: Sequence[int], names: Sequence[str]) -> str:
    factors = [repr(float(coeff))]
    for name, e in zip(names, exps):
        if e == 1:
            factors.append(name)
        elif e > 1:
            factors.append(f"{name}^{int(e)}")
    return "*".join(factors)


def _offending(expr: Any, syms: Sequence[Any]) -> str:
    """The first subterm of ``expr`` that keeps it from being a polynomial in ``syms``."""
    import sympy

    for sub in sympy.preorder_traversal(expr):
        if isinstance(sub, sympy.Pow):
            base, e = sub.args
            if base.has(*syms) and not (e.is_Integer and e >= 0):
                return str(sub)
        elif isinstance(sub, sympy.Function) and sub.has(*syms):
            return str(sub)
    return str(expr)


def expressions_from_sympy(
    states: Sequence[Any],
    f: Sequence[Any],
    *,
    trim: Optional[Sequence[float]] = None,
    physical: bool = False,
) -> List[str]:
    """One expression string per component of ``f``, in the model file's syntax.

    Each component must be a polynomial in ``states`` with numeric coefficients; with
    ``physical`` it is first expanded about ``trim`` (``x -> trim + x``).
    """
    import sympy

    syms = [sympy.sympify(s) for s in states]
    bad = [str(s) for s in syms if not isinstance(s, sympy.Symbol)]
    if bad:
        raise InputError(f"states must be SymPy symbols, got {', '.join(bad)}")
    names = [str(s) for s in syms]
    if len(set(names)) != len(names):
        raise InputError(f"state names must be distinct, got {', '.join(names)}")
    f = list(f)
    if len(f) != len(syms):
        raise InputError(
            f"the field has {len(f)} components, the model has {len(syms)} states ({', '.join(names)})"
        )
    if physical:
        if trim is None:
            raise InputError("physical=True needs the trim (the field is expanded about it)")
        if len(trim) != len(syms):
            raise InputError(f"trim has {len(trim)} values, the model has {len(syms)} states")
        shift = {s: s + sympy.Float(float(t)) for s, t in zip(syms, trim)}
    out = []
    for k, (name, comp) in enumerate(zip(names, f)):
        try:
            expr = sympy.sympify(comp)
        except (sympy.SympifyError, TypeError) as e:
            raise InputError(f"f[{k}] ({name}): not a SymPy expression: {e}") from None
        extra = sorted(str(s) for s in expr.free_symbols if s not in syms)
        if extra:
            raise InputError(
                f"f[{k}] ({name}) has symbols that are not states: {', '.join(extra)} "
                f"(substitute their values first, e.g. expr.subs({extra[0]}, 1.0))"
            )
        if physical:
            expr = expr.xreplace(shift)
        if not expr.is_polynomial(*syms):
            raise InputError(
                f"f[{k}] ({name}) is not a polynomial in the states ({', '.join(names)}): "
                f"{_offending(expr, syms)} (roaguard certifies polynomial fields; replace it "
                "by a polynomial fit or a Taylor expansion)"
            )
        poly = sympy.Poly(sympy.expand(expr), *syms)
        terms: List[Tuple[float, Tuple[int, ...]]] = []
        for exps, c in poly.terms():
            try:
                cf = float(c)
            except TypeError:
                raise InputError(f"f[{k}] ({name}): the coefficient {c} is not a number") from None
            if cf != 0.0:
                terms.append((cf, exps))
        if physical:
            const = [c for c, e in terms if sum(e) == 0]
            scale = max((abs(c) for c, e in terms if sum(e) > 0), default=1.0)
            if const and abs(const[0]) > 1e-9 * max(scale, 1.0):
                raise InputError(
                    f"f[{k}] ({name}) is {const[0]:.6g} at the trim: the trim is not an equilibrium"
                )
            terms = [(c, e) for c, e in terms if sum(e) > 0]
        if not terms:
            out.append("0")
            continue
        out.append(" + ".join(_term_string(c, e, names) for c, e in terms))
    return out


def poly_from_terms(terms: Sequence[Tuple[float, Sequence[int]]], syms: Sequence[Any]) -> Any:
    """``sum c * prod(syms ** e)`` as a SymPy expression."""
    import sympy

    total = sympy.Integer(0)
    for c, exps in terms:
        m = sympy.Float(float(c))
        for s, e in zip(syms, exps):
            if e:
                m = m * s ** int(e)
        total += m
    return total
