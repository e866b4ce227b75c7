#!/usr/bin/env python3
"""Draws docs/figures/scaling.svg (cost against cutoff and against modes, log-log) from
criterion's estimates of `cargo bench --bench circuit -- scaling`. Standard library only.

    cargo bench --bench circuit -- scaling && python3 benches/plot_scaling.py
"""
import json
import math
import os
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
CRIT = os.path.join(ROOT, "target", "criterion")
GROUPS = [
    ("scaling_cutoff_reupload forward+grad", "cutoff (re-uploading, 2 modes)"),
    ("scaling_modes_layer c8 forward+grad", "modes (layer circuit, cutoff 8)"),
]


def typical_us(group, x):
    """Criterion's typical estimate (slope when it has one, else the mean), in microseconds."""
    path = os.path.join(CRIT, group, str(x), "new", "estimates.json")
    with open(path) as f:
        est = json.load(f)
    pick = est.get("slope") or est["mean"]
    return pick["point_estimate"] / 1000.0


def series(group):
    d = os.path.join(CRIT, group)
    if not os.path.isdir(d):
        sys.exit(f"no criterion results in {d}: run `cargo bench --bench circuit -- scaling` first")
    xs = sorted(int(x) for x in os.listdir(d) if x.isdigit())
    return [(x, typical_us(group, x)) for x in xs]


def panel(x0, title, pts):
    """One log-log panel at horizontal offset x0 (320 x 240 plot area)."""
    w, h, left, top = 320, 240, x0 + 60, 40
    lx = [math.log10(x) for x, _ in pts]
    ly = [math.log10(y) for _, y in pts]
    xlo, xhi = min(lx), max(lx)
    ylo, yhi = math.floor(min(ly)), math.ceil(max(ly))
    sx = lambda v: left + (v - xlo) / (xhi - xlo or 1) * w
    sy = lambda v: top + h - (v - ylo) / (yhi - ylo or 1) * h
    out = [f'<rect x="{left}" y="{top}" width="{w}" height="{h}" fill="none" stroke="#444"/>']
    for e in range(ylo, yhi + 1):
        y = sy(e)
        label = f"{10 ** e:g} us" if e < 3 else f"{10 ** (e - 3):g} ms"
        out.append(f'<line x1="{left}" y1="{y:.1f}" x2="{left + w}" y2="{y:.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{left - 6}" y="{y + 4:.1f}" text-anchor="end" font-size="11">{label}</text>')
    for (x, _), v in zip(pts, lx):
        out.append(f'<text x="{sx(v):.1f}" y="{top + h + 16}" text-anchor="middle" font-size="11">{x}</text>')
    path = " ".join(f"{sx(a):.1f},{sy(b):.1f}" for a, b in zip(lx, ly))
    out.append(f'<polyline points="{path}" fill="none" stroke="#1f77b4" stroke-width="2"/>')
    for a, b in zip(lx, ly):
        out.append(f'<circle cx="{sx(a):.1f}" cy="{sy(b):.1f}" r="3" fill="#1f77b4"/>')
    out.append(f'<text x="{left + w / 2}" y="{top + h + 34}" text-anchor="middle" font-size="12">{title}</text>')
    return out


def main():
    body = []
    for i, (group, title) in enumerate(GROUPS):
        body += panel(i * 400, title, series(group))
    svg = (
        '<svg xmlns="http://www.w3.org/2000/svg" width="800" height="330" '
        'font-family="sans-serif">\n'
        '<text x="400" y="22" text-anchor="middle" font-size="14">'
        "cvc forward + gradient, one core (criterion)</text>\n" + "\n".join(body) + "\n</svg>\n"
    )
    dst = os.path.join(ROOT, "docs", "figures", "scaling.svg")
    with open(dst, "w") as f:
        f.write(svg)
    print(f"wrote {dst}")


if __name__ == "__main__":
    main()
