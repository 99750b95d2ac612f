"""The Python interface against the Rust library and the command line.

Run with ``bash scripts/test.sh`` (which installs the package and builds the command line),
or ``pytest python/tests`` with the package installed and ``ROAGUARD_BIN`` (or
``target/release/roaguard``) pointing at the command line.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import roaguard
from roaguard import InputError, Verdict

REPO = Path(__file__).resolve().parents[2]

# gtm-sp-cubic as 000 gives it (Appendix A.2 at the trim of Eq 16), typed from the paper's
# polynomial as `roaguard models export gtm-sp-cubic` prints it: shifted coordinates.
SP_TRIM = [0.04926621529090903, 0.0]
SP_BOX = [(-0.08726646259971647, 0.8726646259971648), (-1.2217304763960306, 1.2217304763960306)]
SP_N1 = [8.207015875029361, 1.3131225400046975]


def sp_sympy_model(name: str = "gtm-sp-cubic") -> roaguard.Model:
    a, q = sp.symbols("alpha q")
    f = [
        -1.492063704793584 * a**3
        + 4.238107862260271 * a**2
        + 0.0030623923124999996 * a * q
        + 0.006226214343749995 * q**2
        - 3.2347674913579416 * a
        + 0.9228095412289729 * q,
        -7.227225000000001 * a**3
        + 1.101013509375001 * q**3
        + 18.363725931582483 * a**2
        - 45.33602748254883 * a
        - 4.372278750000001 * q,
    ]
    return roaguard.Model.from_sympy(
        [a, q], f, trim=SP_TRIM, box=SP_BOX, name=name, units=["rad", "rad/s"], shapes={"N1": SP_N1}
    )


def cli() -> str:
    """The `roaguard` command line this package was built with."""
    for cand in [os.environ.get("ROAGUARD_BIN"), REPO / "target/release/roaguard", shutil.which("roaguard")]:
        if cand and Path(cand).is_file():
            return str(cand)
    raise RuntimeError(
        "the roaguard command line was not found: build it (cargo build --release) or set ROAGUARD_BIN"
    )


@pytest.fixture(scope="module")
def builtin_sp() -> roaguard.Model:
    return roaguard.Model.builtin("gtm-sp-cubic")


@pytest.fixture(scope="module")
def sp_cert(builtin_sp: roaguard.Model) -> roaguard.Certificate:
    return roaguard.certify(builtin_sp, "N1", degree=4, progress=False)


def test_sympy_model_is_the_builtin_model(builtin_sp: roaguard.Model) -> None:
    m = sp_sympy_model()
    assert m.field_terms() == builtin_sp.field_terms()
    assert m.fingerprint == builtin_sp.fingerprint
    np.testing.assert_array_equal(m.trim, builtin_sp.trim)


def test_sympy_model_certifies_to_the_builtin_beta(builtin_sp, sp_cert) -> None:
    mine = roaguard.certify(sp_sympy_model("sp-from-sympy"), degree=4, progress=False)
    assert sp_cert.beta > 1.7
    assert abs(mine.beta - sp_cert.beta) <= 1e-9
    assert mine.model_name == "sp-from-sympy"
    assert mine.history and mine.history[-1]["best_beta"] == pytest.approx(mine.beta)


def test_certificate_verifies_and_carries_v(builtin_sp, sp_cert) -> None:
    report = sp_cert.verify()
    assert report.verified and report.fingerprint_matches and report
    names = {c["name"] for c in report.conditions}
    assert names >= {"positivity", "gamma containment", "beta containment"}
    assert all(c["verified"] for c in report.conditions)
    # V as SymPy agrees with the monitor's evaluation of V.
    a, q = sp.symbols("alpha q")
    v = sp_cert.V([a, q])
    mon = sp_cert.monitor()
    x = np.array([SP_TRIM[0] + 0.1, 0.2])
    v_sym = float(v.subs({a: 0.1, q: 0.2}))
    assert v_sym / sp_cert.gamma == pytest.approx(mon.check(x).v_ratio, rel=1e-9)
    assert float(sp_cert.evaluate_v(x)[0]) == pytest.approx(v_sym, rel=1e-9)
    exps, coeffs = sp_cert.v_arrays()
    assert exps.shape == (len(coeffs), 2) and exps.sum(axis=1).max() == sp_cert.degree
    assert set(sp_cert.margins) == {"positivity", "gamma_containment", "beta_containment"}


def test_verify_refuses_another_model(sp_cert) -> None:
    other = sp_sympy_model("another-name")
    report = sp_cert.verify(other)
    assert not report.verified and not report.fingerprint_matches
    assert any("name" in b for b in report.binding)


def _states(cert: roaguard.Certificate, k: int, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = cert.box
    width = hi - lo
    # Inside and around the box, a tenth of them near the certified boundary.
    x = rng.uniform(lo - 0.1 * width, hi + 0.1 * width, size=(k, len(lo)))
    ring = cert.trim + (x[: k // 10] - cert.trim) * 0.15
    return np.vstack([ring, x[k // 10 :]])


@pytest.mark.parametrize("f32", [False, True])
def test_monitor_matches_the_rust_api_bit_for_bit(sp_cert, tmp_path, f32) -> None:
    states = _states(sp_cert, 10_000)
    cert_path = tmp_path / "sp.cert"
    sp_cert.save(cert_path)
    csv = tmp_path / "states.csv"
    with open(csv, "w") as fh:
        fh.write("alpha,q\n")
        fh.writelines(f"{float(a)!r},{float(b)!r}\n" for a, b in states)
    args = [
        cli(),
        "check",
        str(cert_path),
        "--states",
        str(csv),
        "--fingerprint",
        f"{sp_cert.fingerprint:016x}",
    ]
    out = subprocess.run(args + (["--f32"] if f32 else []), check=True, capture_output=True, text=True).stdout
    rows = [line.split(",") for line in out.strip().splitlines()[1:]]
    rust_verdict = np.array([int(r[0]) for r in rows])
    rust_v = np.array([float(r[1]) for r in rows])
    rust_p = np.array([float(r[2]) for r in rows])
    mine = sp_cert.monitor().check_many(states, f32=f32)
    assert len(rows) == len(states)
    np.testing.assert_array_equal(mine.verdict, rust_verdict)
    assert mine.v_ratio.tobytes() == rust_v.tobytes()
    assert mine.p_ratio.tobytes() == rust_p.tobytes()
    # Every verdict occurs, so the comparison covers each path.
    assert set(np.unique(mine.verdict)) == {1, 2, 3}
    one = sp_cert.monitor().check(states[0], f32=f32)
    assert (one.verdict, one.v_ratio) == (Verdict(rust_verdict[0]), rust_v[0])


def test_python_certificate_is_read_by_the_command_line(sp_cert, tmp_path) -> None:
    path = tmp_path / "from-python.cert"
    sp_cert.save(path)
    r = subprocess.run([cli(), "verify", str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{sp_cert.digest:016x}" in r.stdout + r.stderr
    r = subprocess.run([cli(), "inspect", str(path)], check=True, capture_output=True, text=True)
    assert "gtm-sp-cubic" in r.stdout


def test_command_line_certificate_is_read_by_python(tmp_path) -> None:
    path, report = tmp_path / "from-cli.cert", tmp_path / "from-cli.json"
    subprocess.run(
        [
            cli(),
            "-q",
            "certify",
            "gtm-sp-cubic",
            "--degree",
            "2",
            "--out",
            str(path),
            "--report",
            str(report),
        ],
        check=True,
        capture_output=True,
    )
    cert = roaguard.Certificate.load(path)
    assert cert.beta == json.loads(report.read_text())["beta"]
    assert cert.verify().verified
    assert cert.to_bytes() == path.read_bytes()
    mon = roaguard.Monitor(
        path, fingerprint=roaguard.Model.builtin("gtm-sp-cubic").fingerprint, digest=cert.digest
    )
    assert mon.check(cert.trim).verdict == Verdict.INSIDE


def test_monitor_says_what_the_certificate_is_about(sp_cert) -> None:
    assert roaguard.Monitor(sp_cert, unverified=True).model_kind == "polynomial"
    # The short period's certified set reaches below the box's alpha (-5 deg).
    assert sp_cert.monitor().leaves_box
    exact = Path(__file__).resolve().parents[2] / "tests/fixtures/gtm-design-exact-deg2.cert"
    mon = roaguard.Monitor(str(exact), unverified=True)
    assert mon.model_kind == "exact-equations"
    assert "exact-equations" in repr(mon)


def test_pinned_monitor_refuses_another_file(sp_cert, tmp_path) -> None:
    other = roaguard.certify(roaguard.Model.builtin("gtm-sp-cubic"), "N2", degree=2, progress=False)
    with pytest.raises(roaguard.CertificateError, match="digest"):
        roaguard.Monitor(other, fingerprint=sp_cert.fingerprint, digest=sp_cert.digest)
    with pytest.raises(roaguard.CertificateError, match="model"):
        roaguard.Monitor(sp_cert, fingerprint=sp_cert.fingerprint ^ 1, digest=sp_cert.digest)
    # The plain constructor needs the digest (or says it trusts the file).
    with pytest.raises(InputError, match="unverified=True"):
        roaguard.Monitor(sp_cert)
    with pytest.raises(InputError, match="unverified=True"):
        roaguard.Monitor(sp_cert, fingerprint=sp_cert.fingerprint)
    broken = bytearray(sp_cert.to_bytes())
    broken[40] ^= 0xFF
    with pytest.raises(roaguard.CertificateError):
        roaguard.Certificate.from_bytes(bytes(broken))


def test_non_polynomial_sympy_is_a_clear_error() -> None:
    x, y = sp.symbols("x y")
    with pytest.raises(InputError, match=r"f\[1\] \(y\) is not a polynomial.*sin\(x\)"):
        roaguard.Model.from_sympy([x, y], [y, -sp.sin(x) - y])
    with pytest.raises(InputError, match=r"1/x|x\*\*\(-1\)"):
        roaguard.Model.from_sympy([x, y], [y, -x - 1 / x])
    k = sp.Symbol("k")
    with pytest.raises(InputError, match="not states: k"):
        roaguard.Model.from_sympy([x, y], [y, -k * x - y])


def test_wrong_dimensions_are_clear_errors(sp_cert) -> None:
    x, y = sp.symbols("x y")
    with pytest.raises(InputError, match="3 components, the model has 2 states"):
        roaguard.Model.from_sympy([x, y], [y, -x, x])
    with pytest.raises(InputError, match="trim has 3 values"):
        roaguard.Model.from_sympy([x, y], [y, -x - y], trim=[0, 0, 0])
    mon = sp_cert.monitor()
    with pytest.raises(InputError, match="3 values.*2 states"):
        mon.check([0.1, 0.0, 0.0])
    with pytest.raises(InputError, match="3 columns"):
        mon.check_many(np.zeros((4, 3)))
    with pytest.raises(InputError, match="shape"):
        roaguard.certify(roaguard.Model.builtin("gtm-sp-cubic"), np.eye(3), progress=False)


def test_nan_states_are_clear_errors(sp_cert, builtin_sp) -> None:
    mon = sp_cert.monitor()
    with pytest.raises(InputError, match="state 1 is NaN"):
        mon.check([0.05, float("nan")])
    states = np.zeros((5, 2))
    states[3, 0] = np.inf
    with pytest.raises(InputError, match=r"row 3"):
        mon.check_many(states)
    # As flight software sees it: the verdict INVALID.
    assert mon.check([0.05, float("nan")], allow_invalid=True).verdict == Verdict.INVALID
    assert list(mon.check_many(states, allow_invalid=True).verdict) == [1, 1, 1, 0, 1]
    with pytest.raises(InputError, match=r"x0: state 0 \(alpha\) is NaN"):
        builtin_sp.simulate([float("nan"), 0.0])


def test_bad_options_are_clear_errors_before_any_work(builtin_sp) -> None:
    with pytest.raises(InputError, match="unknown option 'max_iter'.*max_iterations"):
        roaguard.certify(builtin_sp, max_iter=3, progress=False)
    with pytest.raises(InputError, match="--degree"):
        roaguard.Options(degree=5)
    with pytest.raises(InputError, match="option 'level_search': unknown variant `sideways`"):
        roaguard.Options(level_search="sideways")
    with pytest.raises(InputError, match="unknown solver option 'tol'"):
        roaguard.Options(solver={"tol": 1e-3})
    with pytest.raises(InputError, match="no built-in model 'gtm-sp-cubik'"):
        roaguard.Model.builtin("gtm-sp-cubik")
    with pytest.raises(InputError, match="uncertain parameters.*rcam-sp-xcg\\[xcg="):
        roaguard.Model.builtin("rcam-sp-xcg")


def test_options_are_the_rust_options() -> None:
    o = roaguard.Options(
        degree=6, level_search="bisection", degree_seed="norm:1e-4", solver={"backend": "clarabel"}
    )
    assert o.degrees == [2, 4, 6]
    assert o.level_search == "bisection" and o.solver["backend"] == "clarabel"
    assert o.degree_seed == {"Norm": 1e-4}
    assert roaguard.Options().max_iterations == 100


@pytest.fixture
def ctrl_c_handler():
    """Python's own Ctrl-C handler for the test: a job started in the background by a shell
    without job control (CI runners, `cmd &` in a script) inherits SIGINT as ignored, and
    then Python installs no handler and a SIGINT does nothing."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def test_ctrl_c_keeps_the_best_certificate_so_far(builtin_sp, tmp_path, ctrl_c_handler) -> None:
    out = tmp_path / "interrupted.cert"
    seen = []

    def progress(event):
        seen.append(event)
        if event["event"] == "iteration" and event["degree"] == 4 and event["iteration"] == 2:
            os.kill(os.getpid(), signal.SIGINT)  # a real Ctrl-C, through Python's handler

    cert = roaguard.certify(builtin_sp, degree=6, out=out, progress=progress)
    assert cert.interrupted
    assert cert.degree == 4 and cert.beta > 1.0
    assert max(e.get("degree", 0) for e in seen) == 4
    assert roaguard.Certificate.load(out).beta == cert.beta
    assert cert.report["stops"][-1]["reason"] == "interrupted"
    assert cert.verify().verified


def test_ctrl_c_before_any_certificate_raises(builtin_sp) -> None:
    def progress(event):
        if event["event"] == "started":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        roaguard.certify(builtin_sp, degree=2, progress=progress)


def test_simulate_returns_numpy_arrays(builtin_sp) -> None:
    t, x = builtin_sp.simulate([0.3, 0.0], t_end=10.0)
    assert t.ndim == 1 and x.shape == (len(t), 2) and t[-1] <= 10.0
    assert np.allclose(x[-1], builtin_sp.trim, atol=1e-6)
    assert builtin_sp.returns_to_trim([0.3, 0.0]) is True


def test_bound_lies_above_the_certificate(sp_cert, builtin_sp) -> None:
    seen = []
    b = roaguard.bound(builtin_sp, "N1", sims=400, progress=lambda n, beta: seen.append((n, beta)))
    assert seen and seen[-1][0] == b.sims
    assert b.beta_mc is not None and b.beta_mc >= sp_cert.beta
    assert builtin_sp.returns_to_trim(b.x_div_physical) is not True


def test_model_from_file_and_strings(tmp_path, builtin_sp) -> None:
    path = tmp_path / "sp.toml"
    path.write_text(builtin_sp.to_toml())
    assert roaguard.Model.load(path).fingerprint == builtin_sp.fingerprint
    m = roaguard.Model.from_expressions(["x1", "x2"], ["-x2", "x1 + (x1^2 - 1)*x2"], box=[(-3, 3), (-3, 3)])
    assert m.degree == 3 and list(m.shapes) == ["box"]
    with pytest.raises(InputError, match="sin"):
        roaguard.Model.from_expressions(["x1", "x2"], ["-x2", "sin(x1)"])
    assert [str(e) for e in m.to_sympy()] == [
        "-1.0*x2",
        str(sp.expand(sp.sympify("1.0*x1**2*x2 + 1.0*x1 - 1.0*x2"))),
    ]


def test_pictures(sp_cert, builtin_sp, tmp_path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    fig = sp_cert.plot(beta_upper=1.77, trajectories=6)
    fig.savefig(tmp_path / "slice.png")
    fig = sp_cert.plot_history()
    fig.savefig(tmp_path / "history.png")
    assert (tmp_path / "slice.png").stat().st_size > 10_000
    svg = sp_cert.svg(tmp_path / "slice.svg")
    assert svg.startswith("<svg") or "<svg" in svg[:200]


def test_a_set_loads_pinned_with_the_command_lines_verdicts(tmp_path) -> None:
    out_dir = tmp_path / "sweep"
    subprocess.run(
        [cli(), "sweep", "gtm-sp-cubic", "--speeds", "40,50", "--degree", "2", "-q", "--out-dir", str(out_dir)],
        check=True,
        capture_output=True,
    )
    set_path = out_dir / "gtm-sp-cubic.set"
    proved = subprocess.run([cli(), "verify", str(set_path)], check=True, capture_output=True, text=True).stdout
    digest = int(proved.split("set digest ")[1].split(":")[0], 16)
    rows = [(40.0, 0.1, 0.0), (41.0, 0.9, 0.5), (50.0, 0.05, -0.1), (60.0, 0.05, 0.0)]
    csv = tmp_path / "rows.csv"
    csv.write_text("".join(f"{s!r},{a!r},{q!r}\n" for s, a, q in rows))
    out = subprocess.run(
        [cli(), "check", str(set_path), "--states", str(csv), "--digest", f"{digest:016x}"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    rust = [line.split(",") for line in out.strip().splitlines()[1:]]
    cells = roaguard.MonitorSet(set_path, digest)
    assert cells.pinned and len(cells) == 2 and cells.dims == 1
    for (s, a, q), r in zip(rows, rust):
        c = cells.check([s], [a, q])
        assert int(c.verdict) == int(r[0])
        for mine, theirs in [(c.v_ratio, float(r[1])), (c.p_ratio, float(r[2]))]:
            # Bit for bit, or both NaN (no certificate's cell: no ratio).
            assert mine == theirs or (np.isnan(mine) and np.isnan(theirs)), (mine, theirs)
    assert {int(r[0]) for r in rust} >= {1, 3}
    # Another digest is refused, and the plain constructor needs one.
    with pytest.raises(roaguard.CertificateError, match="digest"):
        roaguard.MonitorSet(set_path, digest ^ 1)
    with pytest.raises(InputError, match="unverified=True"):
        roaguard.MonitorSet(set_path)
    assert not roaguard.MonitorSet(set_path.read_bytes(), unverified=True).pinned
