"""``shadelab check``: grade an image made by someone else's renderer for a scene, and name the mistake.

    shadelab check IMAGE.png SCENE [--diff OUT.png] [--json]
    shadelab check DIR SCENE [--csv OUT.csv] [--diff DIR_OUT] [--json]

The command line is here (light to import: the CLI's start-up stays fast); the grading is in
grade.py (Grader, read_image, difference_image; the rules are in its docstring).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys

from ..errors import ShadelabError


def __getattr__(name: str):
    # shadelab.check.Grader etc. without importing NumPy for the command line's parser
    import importlib
    grade = importlib.import_module(__name__ + ".grade")
    try:
        return getattr(grade, name)
    except AttributeError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("check", help="grade an image from another renderer against the scene, and name "
                              "the classic mistake that explains it")
    p.add_argument("image", help="a PNG made for SCENE, or a folder of them (one line each and a CSV summary)")
    p.add_argument("scene", help="the .toml/.json scene (or mesh file) the image was made for")
    p.add_argument("--diff", metavar="OUT.png", help="write reference | image | heat map of the difference "
                   "(with a folder: a folder for one NAME.diff.png per image)")
    p.add_argument("--json", action="store_true", help="print one JSON object (a folder: one per line)")
    p.add_argument("--csv", metavar="OUT.csv", help="folder mode: the summary's path (default: check.csv here)")
    from ..cli import add_scene_args
    add_scene_args(p)      # the scene as the image was made: --size, --set, ... as for render
    p.set_defaults(run=run_check)
    return p


def _write_png(path: str, rgb8: np.ndarray) -> None:
    from ..io.images import write_png
    try:
        write_png(path, rgb8)
    except (OSError, ValueError) as e:
        raise ShadelabError(f"cannot write image: {getattr(e, 'strerror', None) or e}", file=path) from None


def run_check(a: argparse.Namespace) -> int:
    from ..cli import cli_scene
    from .grade import Grader, difference_image, read_image, report
    scene = cli_scene(a.scene, a)
    if os.path.isdir(a.image):
        return _run_folder(a, scene)
    if a.csv:
        raise ShadelabError("--csv is for a folder of images", file=a.image)
    image = read_image(a.image, scene)
    grader = Grader(scene)
    result = grader.grade(image)
    if a.diff:
        _write_png(a.diff, difference_image(grader, image, os.path.basename(a.image)))
    print(json.dumps(result.as_json()) if a.json else report(a.image, result))
    return 0 if result.passed else 1


def _run_folder(a: argparse.Namespace, scene) -> int:
    from ..cli import one_line
    from .grade import Grader, _pct, difference_image, read_image
    files = sorted(f for f in os.listdir(a.image) if f.lower().endswith(".png"))
    if not files:
        raise ShadelabError("no .png files in the folder", file=a.image)
    if a.diff:
        try:
            os.makedirs(a.diff, exist_ok=True)
        except OSError as e:
            raise ShadelabError(f"cannot make the folder: {e.strerror or e}", file=a.diff) from None
    grader = Grader(scene)
    rows, status = [], 0
    width = max(len(f) for f in files)
    for name in files:
        path = os.path.join(a.image, name)
        try:
            image = read_image(path, scene)
        except ShadelabError as e:
            status = 2
            rows.append({"file": name, "status": "error", "frac_off": "", "coverage_mismatch": "", "best": "",
                         "best_frac_off": "", "explained": "", "error": one_line(e.reason)})
            print(json.dumps({"file": name, "error": one_line(str(e))}) if a.json
                  else f"{name:<{width}}  ERROR  {one_line(e.reason)}")
            continue
        r = grader.grade(image)
        if not r.passed and status == 0:
            status = 1
        best = r.diagnosis[0] if r.diagnosis else None
        rows.append({"file": name, "status": "pass" if r.passed else "fail", "frac_off": f"{r.frac_off:.6f}",
                     "coverage_mismatch": f"{r.coverage_mismatch:.6f}", "best": best.name if best else "",
                     "best_frac_off": f"{best.frac_off:.6f}" if best else "",
                     "explained": "" if r.passed else ("yes" if r.explained else "no"), "error": ""})
        if a.diff:
            _write_png(os.path.join(a.diff, os.path.splitext(name)[0] + ".diff.png"),
                       difference_image(grader, image, name))
        if a.json:
            print(json.dumps({"file": name, **r.as_json()}))
        else:
            what = "" if r.passed else (f"  {best.name} ({_pct(best.frac_off)})" if r.explained
                                        else "  none of the known mistakes" + (f"; closest {best.name} "
                                                                               f"({_pct(best.frac_off)})" if best else ""))
            print(f"{name:<{width}}  {'PASS' if r.passed else 'FAIL'}  off {_pct(r.frac_off):>8}  coverage "
                  f"{_pct(r.coverage_mismatch):>7}{what}")
    out = a.csv or "check.csv"
    try:
        with open(out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    except OSError as e:
        raise ShadelabError(f"cannot write the summary: {e.strerror or e}", file=out) from None
    n_pass = sum(r["status"] == "pass" for r in rows)
    print(f"{n_pass} passed, {sum(r['status'] == 'fail' for r in rows)} failed, "
          f"{sum(r['status'] == 'error' for r in rows)} unreadable; summary: {out}",
          file=sys.stderr if a.json else sys.stdout)
    return status
