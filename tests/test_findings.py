"""`tumblerstudy findings`: the cheap numbers quoted in the docs are what the code measures now.

Runs the cheap findings (escape slopes at the Fig. 7 setting, from
studies/findings_escape_rates.toml; the escape estimators against the perturbation, from
studies/escape_perturbation.toml and its 200-tracer twin; the radial range explored after n
periods; the share of the layer vertices of Fig. 5(c) where the Jacobian's type differs from
the xz rule; notebook 08's Lyapunov numbers; the period-one points of the surface rbar = 0.62;
the manifold grower's cost, errors and limits, and the manifolds figure)
and checks that README.md, docs/GALLERY.md, docs/escape_estimators.md, docs/chaos.md,
docs/manifolds.md and the docstring quote them. The expensive ones (fixed-point sweeps, the mixing documentation
studies: `tumblerstudy findings --all`) are not run here.
"""

import os
import shutil

import numpy as np
import pytest

from tumblerstudy import findings

ROOT = os.path.join(os.path.dirname(__file__), os.pardir)


@pytest.fixture(scope="module")
def results():
    return findings.run_findings(root=ROOT)


def test_cheap_findings_are_quoted(results):
    assert {f.name for f, _ in results} == {f.name for f in findings.FINDINGS if f.cheap}
    for f, checks in results:
        assert checks
        for fname, phrase, found in checks:
            assert found, f"{fname} no longer quotes what {f.command} measures: {phrase!r}"


def test_cheap_findings_values_make_sense(results):
    v = {f.name: f.values for f, _ in results}
    med = v["escape_slopes"]["median"]
    assert med[1.0] < 1e-15                      # §3: symmetric case, the bulk radius is kept
    assert 0 < med[1.01] < med[1.1] < 1e-2       # larger perturbation, faster escape
    assert 0 < v["p1_curve_types"]["layer_mismatch_pct"] < 10
    # the paper's reading of Fig. 7 (§4.3): a local rate of order 1e-3 at eps_x = 1.1 eps_z,
    # proportional to the perturbation; the net slope (version 1) is below the local rate
    est = v["escape_estimators"]
    rows = est["rows"]
    rates = [rows[r]["escape_window_rate"] for r in sorted(rows)]
    assert np.all(np.diff(rates) > 0) and 3e-4 < rows[1.1]["escape_window_rate"] < 3e-3
    assert all(x["escape_slope_rate"] < x["escape_window_rate"] for x in rows.values())
    for fit in (est["fit20"], est["fit200"]):
        assert 0.8 < fit["loglog"] < 1.2 and fit["scatter_pct"] < 50
    ex = v["escape_exploration"][1.1]["rows"]
    spans = [ex[n][0] for n in sorted(ex)]                  # a tracer's span only grows
    assert np.all(np.diff(spans) >= 0) and 0 < spans[0] < spans[-1] <= 1
    # docs/manifolds.md: the invariance error falls with the tolerances; the figure's branches
    # reach arc length 10, and only the bulk heteroclinic pair coincides
    tol = v["manifold_cost"]["layer_error_by_tolerance"]
    assert np.all(np.diff(tol) < 0)
    fig = v["manifold_limits"]["figure"]
    assert fig["coincidences_bulk"] == 1 and fig["coincidences_layer"] == 0
    assert fig["coincidence_distance"] < 1e-5 and v["manifold_limits"]["crawl_end"] < 1e-6


def test_stale_text_is_reported(tmp_path, capsys):
    """Change a quoted number in a copy of the docs: the command exits 1 and names it."""
    for rel in ("docs/GALLERY.md", "tumblerstudy/dynamics/period_one.py"):
        os.makedirs(tmp_path / os.path.dirname(rel), exist_ok=True)
        shutil.copy(os.path.join(ROOT, rel), tmp_path / rel)
    (tmp_path / "studies").mkdir()
    g = tmp_path / "docs" / "GALLERY.md"
    text = g.read_text(encoding="utf-8")
    assert "except 6 % of the layer vertices" in text
    g.write_text(text.replace("except 6 % of the layer", "except 3 % of the layer"), encoding="utf-8")
    assert findings.main(["--only", "p1_curve_types", "--root", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "MISSING docs/GALLERY.md" in out and "1 missing" in out


def test_bad_input(capsys, tmp_path):
    assert findings.main(["--only", "nope"]) == 2
    assert "--only nope" in capsys.readouterr().err
    assert findings.main(["--root", str(tmp_path)]) == 2
    assert findings.main(["--list"]) == 0


def test_sig_format():
    assert findings.sig(5.677e-5) == "6e-5" and findings.sig(3.16e-4) == "3e-4"
    assert findings.sig(4.1e-14) == "4e-14" and findings.sig(0.0010504) == "1e-3"
