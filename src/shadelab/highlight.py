"""The highlight study: Phong's specular lobe against Blinn-Phong's, and the factor-4 rule.

    shadelab highlight --shininess 8,16,32,64,128 -o highlight.png    # also highlight.svg

Geometry (all vectors unit, in the plane y = 0 of a local frame with the normal n = +Z):

- the light direction (towards the light) l = (-sin theta, 0, cos theta); the study takes theta =
  INCIDENCE = 0 (light along the normal), so n.l = 1 and the specular guard passes;
- the mirror direction r = 2 (n.l) n - l = (sin theta, 0, cos theta);
- the view direction v(phi) = (sin(theta + phi), 0, cos(theta + phi)): v swept in the plane of
  l and n (the x-z plane); phi is the signed angle from r to v, so angle(r, v) = |phi| and
  r.v = cos phi;
- the halfway vector h = normalize(l + v) bisects l and v, at the angle phi / 2 from n, so
  angle(n, h) = angle(r, v) / 2 and n.h = cos(phi / 2), for |phi| < 180 - 2 theta (where l + v
  is not 0; for theta = 0, every phi but 180 degrees).

The profile is the specular factor S of the contract alone (light colour, k_s and n.l held at 1):
Phong(alpha) S = max(r.v, 0)^alpha, Blinn-Phong(alpha') S = max(n.h, 0)^alpha'.  It does not depend
on theta within that range (the horizon of v is not applied: the lobe is studied as a function
of phi).  Widths are full
widths at half maximum in phi (degrees); the lobes are even in phi, so FWHM = 2 phi_half, where
phi_half is found by bisection on S(phi) = 1/2 (to 1e-13 rad) from the vectors above.  In closed
form: Phong phi_half = arccos(2^(-1/alpha)), Blinn phi_half = 2 arccos(2^(-1/alpha')): in this
plane Blinn(alpha) is exactly twice as wide as Phong(alpha) at every exponent, and Blinn(4 alpha) /
Phong(alpha) = 2 arccos(2^(-1/(4 alpha))) / arccos(2^(-1/alpha)) = 1 + ln 2 / (8 alpha) + O(alpha^-2):
the rule "Blinn needs 4 alpha" is exact only as alpha -> infinity, and Blinn(4 alpha) stays a little
wider at every finite exponent.
"""
from __future__ import annotations

import math
import os
from typing import Any, Callable, NamedTuple, Sequence

from .errors import ShadelabError

#: the angle of incidence theta of the geometry above (degrees); the profile does not depend on it
#: for |phi| < 180 - 2 theta, and 0 keeps every exponent's half maximum inside that range
INCIDENCE = 0.0
DEFAULT_SHININESS = (8.0, 16.0, 32.0, 64.0, 128.0)
#: models of the study: (label, lighting, exponent factor)
MODELS = (("Phong(a)", "phong", 1.0), ("Blinn-Phong(a)", "blinn-phong", 1.0), ("Blinn-Phong(4a)", "blinn-phong", 4.0))


def vectors(phi: float, theta: float = INCIDENCE) -> dict[str, tuple[float, float, float]]:
    """n, l, r, v, h of the geometry above for the signed angle phi (radians) from r to v."""
    t = math.radians(theta)
    n = (0.0, 0.0, 1.0)
    l = (-math.sin(t), 0.0, math.cos(t))
    nl = l[2]
    r = (2.0 * nl * n[0] - l[0], 2.0 * nl * n[1] - l[1], 2.0 * nl * n[2] - l[2])
    v = (math.sin(t + phi), 0.0, math.cos(t + phi))
    s = (l[0] + v[0], l[1] + v[1], l[2] + v[2])
    k = math.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2)
    h = (s[0] / k, s[1] / k, s[2] / k) if k > 0 else (0.0, 0.0, 0.0)
    return {"n": n, "l": l, "r": r, "v": v, "h": h}


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def specular(phi: float, alpha: float, lighting: str, theta: float = INCIDENCE) -> float:
    """S at the signed angle phi (radians) between r and v: max(r.v, 0)^alpha for "phong",
    max(n.h, 0)^alpha for "blinn-phong" (alpha: the exponent actually used)."""
    w = vectors(phi, theta)
    base = _dot(w["r"], w["v"]) if lighting == "phong" else _dot(w["n"], w["h"])
    return max(base, 0.0) ** alpha


def half_max_angle(f: Callable[[float], float], hi: float, tol: float = 1e-13) -> float:
    """The phi in [0, hi] with f(phi) = f(0) / 2, by bisection (f decreasing on [0, hi], f(hi) < f(0) / 2)."""
    target = f(0.0) / 2
    lo = 0.0
    if not f(hi) < target:
        raise ValueError("the profile does not fall to half its peak in the range")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if f(mid) > target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def fwhm(alpha: float, lighting: str, theta: float = INCIDENCE) -> float:
    """Full width at half maximum (degrees) of the lobe with exponent alpha (the one used)."""
    # where r.v, resp. n.h, reaches 0 (Blinn: or where l + v does, beyond which h turns over)
    hi = math.pi / 2 if lighting == "phong" else math.pi - math.radians(2 * theta)
    return 2.0 * math.degrees(half_max_angle(lambda p: specular(p, alpha, lighting, theta), hi))


class Row(NamedTuple):
    alpha: float
    phong: float            # FWHM of Phong(alpha), degrees
    blinn: float            # FWHM of Blinn-Phong(alpha)
    blinn4: float           # FWHM of Blinn-Phong(4 alpha)

    @property
    def ratio_same(self) -> float:
        return self.blinn / self.phong

    @property
    def ratio4(self) -> float:
        """Blinn(4 alpha) / Phong(alpha): 1 where the factor-4 rule holds."""
        return self.blinn4 / self.phong


def study(shininess: Sequence[float]) -> list[Row]:
    return [Row(a, fwhm(a, "phong"), fwhm(a, "blinn-phong"), fwhm(4 * a, "blinn-phong")) for a in shininess]


def drift_exponent(limit: float = 0.01) -> float:
    """The exponent alpha below which Blinn(4 alpha) is more than `limit` (relative) wider than
    Phong(alpha) (the ratio falls monotonically to 1; bisection on log alpha)."""
    def off(a: float) -> float:
        return fwhm(4 * a, "blinn-phong") / fwhm(a, "phong") - 1.0
    lo, hi = 1e-3, 1e6
    while hi / lo > 1 + 1e-6:
        mid = math.sqrt(lo * hi)
        if off(mid) > limit:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def table(rows: Sequence[Row]) -> str:
    """The widths and ratios as a text table, with what they say about the factor-4 rule."""
    head = (f"{'alpha':>8}  {'FWHM Phong(a)':>13}  {'Blinn(a)':>9}  {'Blinn(4a)':>9}  "
            f"{'Blinn(a)/Phong':>14}  {'Blinn(4a)/Phong':>15}  {'1+ln2/(8a)':>10}")
    lines = [head]
    for r in rows:
        lines.append(f"{_num(r.alpha):>8}  {r.phong:>12.4f}\N{DEGREE SIGN}  {r.blinn:>8.4f}\N{DEGREE SIGN}  "
                     f"{r.blinn4:>8.4f}\N{DEGREE SIGN}  {r.ratio_same:>14.6f}  {r.ratio4:>15.6f}  "
                     f"{1 + math.log(2) / (8 * r.alpha):>10.6f}")
    a1 = drift_exponent(0.01)
    lines.append("")
    lines.append("Geometry: l, n, v coplanar, v swept in their plane; width = FWHM of the specular factor over "
                 "angle(r, v), where angle(n, h) = angle(r, v) / 2.")
    lines.append("Blinn-Phong with the same exponent is exactly 2x as wide as Phong here; with 4 alpha the widths "
                 "agree only in the limit:")
    for r in rows:
        lines.append(f"  alpha = {_num(r.alpha)}: Blinn(4a) is {100 * (r.ratio4 - 1):.3f} % wider than Phong(a)")
    lines.append(f"The factor-4 rule drifts past 1 % below alpha = {a1:.2f} (2 % below alpha = "
                 f"{drift_exponent(0.02):.2f}); the excess falls as ln 2 / (8 alpha), exact only as alpha -> infinity.")
    return "\n".join(lines)


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def plot(shininess: Sequence[float], rows: Sequence[Row] | None = None):
    """A matplotlib Figure (made without pyplot, so no GUI backend is touched): one column per
    exponent; on top the three lobes over phi = signed angle(r, v) in degrees with the half maximum
    marked, below the difference Blinn-Phong(4 alpha) - Phong(alpha) (where the rule drifts)."""
    from matplotlib.figure import Figure
    rows = list(rows) if rows is not None else study(shininess)
    n = len(rows)
    fig = Figure(figsize=(3.2 * n, 5.2), layout="constrained")
    axes = fig.subplots(2, n, sharex="col", squeeze=False, height_ratios=(2.2, 1))
    colors = ("#c0392b", "#2471a3", "#27ae60")
    steps = 721
    for k, row in enumerate(rows):
        ax, dx = axes[0][k], axes[1][k]
        span = min(90.0, max(10.0, 1.6 * row.blinn / 2))
        xs = [-span + 2 * span * i / (steps - 1) for i in range(steps)]
        widths = (row.phong, row.blinn, row.blinn4)
        curves = []
        for (label, lighting, factor), color, width in zip(MODELS, colors, widths):
            a = factor * row.alpha
            ys = [specular(math.radians(x), a, lighting) for x in xs]
            curves.append(ys)
            name = ("Phong" if lighting == "phong" else "Blinn-Phong") + f"({_num(a)})"
            style = "--" if factor != 1 else "-"
            ax.plot(xs, ys, style, color=color, lw=1.6, label=f"{name}: FWHM {width:.2f}\N{DEGREE SIGN}")
            ax.plot([-width / 2, width / 2], [0.5, 0.5], "|", color=color, ms=10)
        ax.axhline(0.5, color="0.6", lw=0.8, ls=":")
        ax.set_title(f"\N{GREEK SMALL LETTER ALPHA} = {_num(row.alpha)}: Blinn(4\N{GREEK SMALL LETTER ALPHA}) "
                     f"{100 * (row.ratio4 - 1):.2f} % wider", fontsize=9)
        ax.set_xlim(-span, span)
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.02), frameon=False)
        ax.tick_params(labelbottom=False)
        dx.plot(xs, [b - p for b, p in zip(curves[2], curves[0])], color=colors[2], lw=1.4)
        dx.axhline(0.0, color="0.6", lw=0.8)
        dx.set_xlabel("angle(r, v), v in the plane of l, n (degrees)", fontsize=8)
    axes[0][0].set_ylabel("specular factor S")
    axes[1][0].set_ylabel("Blinn(4\N{GREEK SMALL LETTER ALPHA}) - Phong(\N{GREEK SMALL LETTER ALPHA})", fontsize=8)
    fig.suptitle("Specular lobe across a highlight, l, n, v coplanar: angle(n, h) = angle(r, v) / 2", fontsize=10)
    return fig


def save(fig, base: str) -> list[str]:
    """BASE.png and BASE.svg, each written to a temporary file and renamed, with the usual
    permissions (the SVG without a date and with fixed ids, so its bytes repeat)."""
    from matplotlib import rc_context
    from .io.images import replacing
    written = []
    for ext in (".png", ".svg"):
        path = base + ext
        with replacing(path) as tmp, open(tmp, "wb") as f, \
                rc_context({"svg.hashsalt": "shadelab", "svg.fonttype": "path"}):
            fig.savefig(f, format=ext[1:], dpi=110, metadata={"Date": None} if ext == ".svg" else None)
        written.append(path)
    return written


def parse_shininess(text: str) -> list[float]:
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            a = float(part)
        except ValueError:
            raise ShadelabError(f"expected numbers separated by commas, got {part!r}", field="--shininess") from None
        if not (math.isfinite(a) and 0 < a <= 1e6):
            raise ShadelabError(f"each exponent must be > 0 and at most 1e6, got {part}", field="--shininess")
        out.append(a)
    return out


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "highlight", help="plot Phong's and Blinn-Phong's specular lobes and test the factor-4 rule",
        description="Plot (PNG and SVG) the specular factor across a highlight for Phong(a), Blinn-Phong(a) and "
                    "Blinn-Phong(4a) with l, n, v coplanar (v swept in their plane, over angle(r, v)), and print "
                    "their full widths at half maximum and how close Blinn(4a) comes to Phong(a).")
    p.add_argument("--shininess", default=",".join(_num(a) for a in DEFAULT_SHININESS), metavar="A1,A2,...",
                   help="Phong exponents (default 8,16,32,64,128)")
    p.add_argument("-o", "--output", default="highlight.png",
                   help="the plot: BASE.png and BASE.svg are both written (default highlight.png)")
    p.set_defaults(run=run)


def run(a: Any) -> int:
    base, ext = os.path.splitext(a.output)
    if ext.lower() not in (".png", ".svg"):
        raise ShadelabError(f"unknown plot type {ext or '(none)'!r}; expected .png or .svg (both are written)",
                            file=a.output)
    shininess = parse_shininess(a.shininess)
    rows = study(shininess)
    try:
        written = save(plot(shininess, rows), base)
    except (OSError, ValueError) as e:      # ValueError: a path with a NUL byte
        raise ShadelabError(f"cannot write the plot: {getattr(e, 'strerror', None) or e}", file=a.output) from None
    print(table(rows))
    print(f"wrote {', '.join(written)}")
    return 0


__all__ = ["INCIDENCE", "vectors", "specular", "half_max_angle", "fwhm", "Row", "study", "drift_exponent",
           "table", "plot", "save", "add_parser"]
