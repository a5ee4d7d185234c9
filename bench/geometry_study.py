"""The station-geometry study's table: backward docking against the marker geometry.

Reads the ``results.json`` of ``dockrl sweep`` runs over the docking envs'
station parameters (``sweeps/backward-marker-{spacing,offset,size}.toml``)
and prints, per swept value: success and false-positive rates pooled over the
seeds' test trials with their 95 % Wilson intervals, and the paired
difference to the default station at the same seed (same teleop, training and
test seeds; the geometry changes what the operator and the policy see) as the
mean over seeds with its 95 % t interval. The default station's rows are the
cells whose geometry parameters are all at their defaults (the spacing
sweep's 0.07 point), wherever they are. Last line: one JSON object.

    .venv/bin/python bench/geometry_study.py sweeps/runs/backward-marker-spacing \\
        sweeps/runs/backward-marker-offset sweeps/runs/backward-marker-size
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from dockrl.evaluation.envs.docking.scenario import DEFAULT_GEOMETRY, GEOMETRY_KEYS
from dockrl.evaluation.metrics import mean_interval, wilson_interval

METRICS = ("success", "false_positive")


def _load(path: Path) -> dict[str, Any]:
    file = path / "results.json" if path.is_dir() else path
    data: dict[str, Any] = json.loads(file.read_text())
    return data


def _geometry(row: dict[str, Any], params: dict[str, Any]) -> dict[str, float]:
    default = {k: float(getattr(DEFAULT_GEOMETRY, k)) for k in GEOMETRY_KEYS}
    return {k: float(row.get(k, params.get(k, default[k]))) for k in GEOMETRY_KEYS}


def _point(rows: list[dict[str, Any]], base: dict[int, dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"seeds": len(rows)}
    trials = sum(int(r["episodes"]) for r in rows)
    for m in METRICS:
        count = round(sum(float(r[m]) * int(r["episodes"]) for r in rows))
        lo, hi = wilson_interval(count, trials)
        out[m] = {"count": count, "trials": trials, "rate": count / trials, "ci95": [lo, hi]}
        diffs = [float(r[m]) - float(base[r["seed"]][m]) for r in rows if r["seed"] in base]
        if diffs:
            mean, dlo, dhi = mean_interval(diffs)
            out[m]["diff_vs_default"] = {"mean": mean, "ci95": [dlo, dhi], "n": len(diffs)}
    return out


def study(paths: list[Path]) -> dict[str, Any]:
    """Per swept geometry parameter and value: pooled rates and paired differences."""
    runs = [_load(p) for p in paths]
    base: dict[int, dict[str, Any]] = {}
    for run in runs:
        for row in run["rows"]:
            if _geometry(row, run["params"]) == _geometry({}, {}):
                base[int(row["seed"])] = row
    out: dict[str, Any] = {"default": _point(list(base.values()), base), "params": {}}
    for run in runs:
        for name, values in run["grid"].items():
            if name not in GEOMETRY_KEYS:
                continue
            per_value = {}
            for v in values:
                rows = [r for r in run["rows"] if float(r[name]) == float(v)]
                per_value[str(v)] = _point(rows, base)
            out["params"][name] = per_value
    return out


def _fmt(entry: dict[str, Any], metric: str) -> str:
    e = entry[metric]
    lo, hi = e["ci95"]
    text = f"{e['count']}/{e['trials']} = {e['rate']:.3f} [{lo:.3f}, {hi:.3f}]"
    d = e.get("diff_vs_default")
    if d is not None:
        text += f" | {d['mean']:+.3f} [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}]"
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="sweep output dirs or results.json files")
    args = ap.parse_args()
    res = study(args.runs)
    print("| parameter | value | success (95 %) | vs default (paired, 95 % t) "
          "| false pos. (95 %) | vs default (paired, 95 % t) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    d = res["default"]
    print(f"| default | — | {_fmt(d, 'success')} | {_fmt(d, 'false_positive')} |")
    for name, per_value in res["params"].items():
        for v, entry in per_value.items():
            print(f"| {name} | {v} | {_fmt(entry, 'success')} | {_fmt(entry, 'false_positive')} |")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
