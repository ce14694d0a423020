import math

from tumblerstudy.demo import main


def test_demo_prints_invariant_and_bowl_depth(capsys):
    assert main(["--tracers", "50", "--periods", "100"]) == 0
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if "bulk radius" in ln]
    sym, nonsym = (float(ln.split("=")[1].split()[0]) for ln in lines)
    assert sym < 1e-12 < 1e-3 < nonsym
    assert "analytic sqrt(c) = 0.5449" in out and "numeric (period = theta on x=z=0) = 0.5449" in out
