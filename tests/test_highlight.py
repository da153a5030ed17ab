"""shadelab highlight: widths against closed forms, the geometry, the renderer's own specular
factor, the factor-4 rule's limit; the PNG/SVG files and one-line errors."""
import math

import pytest

from shadelab.cli import main
from shadelab.highlight import fwhm, specular, study, vectors

pytest.importorskip("matplotlib", reason="matplotlib is not installed (the 'lab' extra)")


def _angle(a, b):
    return math.degrees(math.acos(max(-1.0, min(1.0, sum(x * y for x, y in zip(a, b))))))


@pytest.mark.parametrize("alpha", [1, 2.5, 8, 16, 32, 64, 128, 1000])
def test_widths_match_closed_forms(alpha):
    phong = 2 * math.degrees(math.acos(0.5 ** (1 / alpha)))
    assert fwhm(alpha, "phong") == pytest.approx(phong, abs=1e-9)
    # with l, n, v coplanar angle(n, h) = angle(r, v) / 2: Blinn's half-max angle is 2 arccos(2^(-1/a'))
    for a in (alpha, 4 * alpha):
        assert fwhm(a, "blinn-phong") == pytest.approx(4 * math.degrees(math.acos(0.5 ** (1 / a))), abs=1e-9)
    if alpha >= 2:     # the width does not depend on the incidence (while l + v stays off 0)
        assert fwhm(alpha, "phong", theta=30.0) == pytest.approx(phong, abs=1e-9)
        assert fwhm(alpha, "blinn-phong", theta=30.0) == pytest.approx(fwhm(alpha, "blinn-phong"), abs=1e-9)


@pytest.mark.parametrize("theta", [0.0, 30.0])
@pytest.mark.parametrize("phi_deg", [-70, -33.3, -5, 0, 1e-3, 12, 45, 80])
def test_coplanar_geometry(phi_deg, theta):
    w = vectors(math.radians(phi_deg), theta)
    for name in ("n", "l", "r", "v", "h"):
        assert math.fsum(x * x for x in w[name]) == pytest.approx(1.0, abs=1e-14)
        assert w[name][1] == 0.0                                   # all in the plane y = 0
    assert _angle(w["r"], w["v"]) == pytest.approx(abs(phi_deg), abs=1e-5)
    assert _angle(w["r"], w["v"]) == pytest.approx(2 * _angle(w["n"], w["h"]), abs=1e-4)
    assert _angle(w["n"], w["l"]) == pytest.approx(_angle(w["n"], w["r"]), abs=1e-9)   # r mirrors l


def test_profile_is_the_renderers_specular_factor():
    np = pytest.importorskip("numpy")
    from shadelab import kernels

    def f(n, l, v, nl, alpha, blinn, mistakes):
        """S as the kernels make it: specular_base (its Python source), power_rows, specular_factor."""
        w = kernels.point_rows()
        kernels.point_view(w)[kernels.WSPEC, 0] = kernels.specular_base.py_func(n, l, v, nl, blinn, mistakes)
        kernels.power_rows(w, kernels.WSPEC, (np.uint64(0), np.uint64(1)), alpha, False)
        return kernels.specular_factor.py_func(kernels.point_view(w)[kernels.WSPEC, 0], nl, mistakes)
    for theta, phi_deg in [(t, p) for t in (0.0, 30.0) for p in (-60, -20, -3, 0, 7, 25, 55)]:
        w = vectors(math.radians(phi_deg), theta)
        n, l, v = (np.array(w[k]) for k in ("n", "l", "v"))
        nl = float(n @ l)
        for alpha in (1.0, 8.0, 32.0, 37.5):
            assert specular(math.radians(phi_deg), alpha, "phong", theta) == pytest.approx(
                f(n, l, v, nl, alpha, False, 0), rel=1e-12, abs=1e-300)
            assert specular(math.radians(phi_deg), alpha, "blinn-phong", theta) == pytest.approx(
                f(n, l, v, nl, alpha, True, 0), rel=1e-12, abs=1e-300)


def test_factor_four_rule_holds_only_in_the_limit():
    rows = study([2, 8, 32, 128, 2048, 1e5])
    ratios = [r.ratio4 for r in rows]
    assert all(a > b > 1 for a, b in zip(ratios, ratios[1:]))           # always wider, less and less
    for r in rows:
        assert r.ratio_same == pytest.approx(2.0, abs=1e-10)             # same exponent: exactly 2x here
        # 1 + ln 2 / (8 a) + O(1 / a^2)
        assert r.ratio4 - 1 == pytest.approx(math.log(2) / (8 * r.alpha), rel=2.0 / r.alpha)
    assert ratios[-1] - 1 < 1e-5


def test_cli_writes_png_and_svg_and_prints_the_table(tmp_path, capsys):
    out = tmp_path / "lobes.png"
    assert main(["highlight", "--shininess", "8,32", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    row8 = next(line for line in text.splitlines() if line.split() and line.split()[0] == "8")
    assert f"{2 * math.degrees(math.acos(0.5 ** (1 / 8))):.4f}" in row8
    assert "1.010927" in row8                                   # Blinn(32) / Phong(8)
    assert "drifts past 1 % below alpha = 8.7" in text
    from PIL import Image
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > im.size[1] > 100
    svg = (tmp_path / "lobes.svg").read_bytes()
    assert svg.startswith(b"<?xml") and b"<svg" in svg
    assert main(["highlight", "--shininess", "8,32", "-o", str(tmp_path / "lobes.svg")]) == 0
    assert (tmp_path / "lobes.svg").read_bytes() == svg         # the same bytes on every run


@pytest.mark.parametrize("args, needle", [
    (["--shininess", "8,abc"], "--shininess"),
    (["--shininess", "0"], "> 0"),
    (["--shininess", "8,inf"], "> 0"),
    (["-o", "plot.jpg"], ".jpg"),
    (["-o", "plot"], "(none)"),
    (["-o", "no/such/folder/plot.png"], "cannot write"),
])
def test_bad_input(tmp_path, monkeypatch, capsys, args, needle):
    monkeypatch.chdir(tmp_path)
    assert main(["highlight", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("shadelab: error: ") and err.count("\n") == 1 and needle in err, err
    assert list(tmp_path.iterdir()) == []
