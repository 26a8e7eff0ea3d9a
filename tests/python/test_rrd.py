"""Reads Flyknot's Rerun recordings back with the Rerun Python SDK of the same version.

Usage: python tests/python/test_rrd.py PATH/TO/flyknot

For each design it records `flyknot record DESIGN -o FILE.rrd`, exports the setpoint CSVs
(`flyknot export DESIGN --out DIR`), and checks that:
- `rerun rrd verify FILE.rrd` passes;
- the documented entities exist (bars, knot planes and points, every vehicle's position,
  heading, path, rope force and speed, every link's rope), and the bars are static;
- each vehicle's logged positions equal its CSV's at the same times (to float32 precision);
- each link's rope, at the end, is its catenary from the plan (first and last point on the knots);
- a design with violations logs each as a `feasibility` text entry;
- `flyknot simulate DESIGN --record FILE.rrd` logs each link's simulated rope over time, ending
  on the settled rope the JSON report gives, from the anchor.
Exits non-zero on the first failure.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import rerun as rr

ROOT = Path(__file__).resolve().parents[2]
DESIGNS = [
    ROOT / "server/tests/fixtures/crossing-pair.json",
    ROOT / "designs/munter-hitch-experiment.json",
    ROOT / "designs/infeasible-demo.json",
]
# Points3D positions are float32: about 1e-7 relative, so 1e-5 m on a 20 m site.
POSITION_TOLERANCE_M = 1e-5


def run(*args: str) -> str:
    out = subprocess.run(args, check=True, capture_output=True, text=True)
    return out.stdout


def micros(t: float) -> int:
    return round(t * 1e6)


def column(table, name: str) -> list:
    return table.column(name).to_pylist()


def check_design(flyknot: str, rerun_cli: str, design: Path, work: Path) -> None:
    rrd = work / f"{design.stem}.rrd"
    out = work / design.stem
    run(flyknot, "record", str(design), "-o", str(rrd))
    run(flyknot, "export", str(design), "--out", str(out))
    plan = json.loads(run(flyknot, "plan", str(design), "--json"))
    verify = subprocess.run([rerun_cli, "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert verify.returncode == 0, f"rerun rrd verify {rrd}: {verify.stdout}{verify.stderr}"

    store = rr.experimental.RrdReader(str(rrd)).stream().collect()
    summary = store.summary()
    entities = {line.split(" ", 1)[0] for line in summary.splitlines() if line.startswith("/")}
    spec = json.loads(design.read_text())
    expected = {f"/structure/bars/{b['id']}" for b in spec["bars"]}
    for k in plan["knots"]:
        if k["plane"] is not None:
            expected.add(f"/structure/knots/{k['id']}/plane")
        if k["points"] is not None:
            expected.add(f"/structure/knots/{k['id']}/points")
    flying = [v for v in plan["vehicles"] if v["segments"]]
    for v in flying:
        for part in ["position", "heading", "path", "rope_force", "speed"]:
            expected.add(f"/vehicles/{v['id']}/{part}")
        if v["delays"]:
            expected.add(f"/vehicles/{v['id']}/delays")
    done = [link for link in plan["links"] if link["t_done"] is not None and link["catenary"]]
    for link in done:
        expected.add("/ropes/" + link["id"].replace(">", "\\>"))
    if plan["feasibility"]["violations"]:
        expected.add("/feasibility")
    missing = expected - entities
    assert not missing, f"{design.name}: missing entities {sorted(missing)}; have {sorted(entities)}"
    for line in summary.splitlines():
        if line.startswith("/structure/"):
            assert "static=True" in line, f"{design.name}: not static: {line}"

    for v in flying:
        rows = list(csv.DictReader((out / f"{v['id']}.csv").open()))
        assert rows, f"{design.name}: empty CSV for {v['id']}"
        entity = f"/vehicles/{v['id']}/position"
        table = store.reader("time", contents=entity).to_arrow_table()
        logged = {}
        for t, pos in zip(column(table, "time"), column(table, f"{entity}:Points3D:positions")):
            if pos:
                logged[micros(t.total_seconds())] = pos[0]
        assert len(logged) == len(rows), f"{v['id']}: {len(logged)} logged positions, {len(rows)} CSV rows"
        worst = 0.0
        for row in rows:
            key = micros(float(row["t"]))
            assert key in logged, f"{v['id']}: no position logged at t = {row['t']}"
            p = logged[key]
            worst = max(worst, math.dist(p, [float(row["x"]), float(row["y"]), float(row["z"])]))
        assert worst <= POSITION_TOLERANCE_M, f"{v['id']}: logged positions differ from the CSV by {worst} m"
        print(f"{design.name}: {v['id']}: {len(rows)} positions equal the CSV within {worst:.2e} m")

    for link in done:
        entity = "/ropes/" + link["id"].replace(">", "\\>")
        table = store.reader("time", contents=entity).to_arrow_table()
        strips = [s for s in column(table, f"{entity}:LineStrips3D:strips") if s]
        last = strips[-1][0]
        points = link["catenary"]["points"]
        assert len(last) == len(points), f"{link['id']}: the final rope is not the catenary"
        for a, b in zip(last, points):
            assert math.dist(a, b) <= POSITION_TOLERANCE_M, f"{link['id']}: rope point {a} != {b}"

    if plan["feasibility"]["violations"]:
        table = store.reader("time", contents="/feasibility").to_arrow_table()
        texts = [t for t in column(table, "/feasibility:TextLog:text") if t]
        flat = [x for t in texts for x in (t if isinstance(t, list) else [t])]
        for violation in plan["feasibility"]["violations"]:
            assert any(violation["message"] in t for t in flat), f"not logged: {violation['message']}"
        print(f"{design.name}: {len(flat)} violations logged as text")


def check_simulated(flyknot: str, rerun_cli: str, design: Path, work: Path) -> None:
    rrd = work / f"{design.stem}-simulated.rrd"
    done = subprocess.run(
        [flyknot, "simulate", str(design), "--json", "--record", str(rrd)],
        capture_output=True,
        text=True,
    )
    assert done.returncode in (0, 1), f"simulate {design.name}: {done.stderr}"
    report = json.loads(done.stdout)
    verify = subprocess.run([rerun_cli, "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert verify.returncode == 0, f"rerun rrd verify {rrd}: {verify.stdout}{verify.stderr}"
    store = rr.experimental.RrdReader(str(rrd)).stream().collect()
    settled = report["ropes"][0]["points"]
    for link in report["links"]:
        entity = "/ropes/" + link["id"].replace(">", "\\>") + "/simulated"
        table = store.reader("time", contents=entity).to_arrow_table()
        strips = [s[0] for s in column(table, f"{entity}:LineStrips3D:strips") if s]
        assert len(strips) > 10, f"{entity}: {len(strips)} frames"
        assert len(strips[0]) < len(strips[-1]), f"{entity}: the rope does not grow as it is laid"
        # The last frame is the settled rope, from the anchor on: within 1 mm, since the last
        # frame may come up to 0.1 s before the ropes are found at rest.
        for a, b in zip(strips[-1], settled):
            assert math.dist(a, b) <= 1e-3, f"{entity}: {a} != settled {b}"
    print(f"{design.name}: simulated ropes logged, {len(strips)} frames")


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    flyknot = sys.argv[1]
    rerun_cli = str(Path(sys.executable).parent / "rerun")
    with tempfile.TemporaryDirectory(prefix="flyknot-rrd-") as tmp:
        for design in DESIGNS:
            check_design(flyknot, rerun_cli, design, Path(tmp))
        check_simulated(flyknot, rerun_cli, ROOT / "designs/munter-hitch-experiment.json", Path(tmp))
    print("rrd checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
