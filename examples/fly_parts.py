"""Fly one vehicle's Flyknot parts on a Crazyflie with cflib's high-level commander.

Usage: python examples/fly_parts.py URI PARTS_DIR

PARTS_DIR is one vehicle's folder of `flyknot export DESIGN --out DIR --format crazyflie
--max-pieces 15` (its `manifest.json` and `part-<k>.csv`). The trajectory memory (4 KB: 31
pieces of 132 bytes) is used as two slots of 15 pieces: part k is uploaded into slot k % 2 and
defined as trajectory id k % 2 + 1, so the next part is uploaded into the other slot while this
one flies, and started the moment this one ends (at its manifest `t_start`, counted from the
first part's start).

Safe timing: an upload must finish before the part flying ends. The script uploads part k + 1
as soon as part k has started and checks that it is done before part k's end; a part shorter
than `MIN_PART_S` leaves too little time for the next upload over the radio, and is refused
before take-off rather than discovered in the air. If an upload is late anyway, the vehicle
holds the last setpoint of the part that ended (it stops there) until the next part starts;
the script reports it.

Before the first part the vehicle must hover at the first part's start (the plan starts on
the ground at `home`: take off there first, e.g. `hlc.takeoff`, then `go_to` the start).
"""

from __future__ import annotations

import csv
import json
import sys
import time
from pathlib import Path

SLOT_PIECES = 15
PIECE_BYTES = 132
MIN_PART_S = 1.0


def read_part(path: Path) -> list[list[float]]:
    """Rows of a part: duration, then 8 coefficients each of x, y, z and yaw."""
    with path.open() as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    if len(header) != 33 or header[0] != "Duration":
        raise ValueError(f"{path}: not the poly layout (33 columns)")
    return [[float(v) for v in row] for row in body]


def plan_parts(folder: Path) -> list[dict]:
    """The manifest's parts with their rows, checked to fit the two slots and the timing."""
    manifest = json.loads((folder / "manifest.json").read_text())
    parts = manifest["parts"]
    for k, part in enumerate(parts):
        part["rows"] = read_part(folder / part["file"])
        if len(part["rows"]) > SLOT_PIECES:
            raise ValueError(
                f"part {k} has {len(part['rows'])} pieces; export with --max-pieces {SLOT_PIECES}"
            )
        if k + 1 < len(parts) and part["duration"] < MIN_PART_S:
            raise ValueError(
                f"part {k} lasts {part['duration']:.2f} s, too short to upload part {k + 1} meanwhile"
            )
    return parts


def upload(cf, mem_types, part: dict, slot: int) -> None:
    """Writes a part into memory slot `slot` and defines it as trajectory `slot + 1`."""
    Poly, Poly4D = mem_types
    trajectory_mem = cf.mem.get_mems(mem_types.TYPE_TRAJ)[0]
    trajectory_mem.trajectory = [
        Poly4D(r[0], Poly(r[1:9]), Poly(r[9:17]), Poly(r[17:25]), Poly(r[25:33]))
        for r in part["rows"]
    ]
    offset = slot * SLOT_PIECES * PIECE_BYTES
    if not trajectory_mem.write_data_sync(start_addr=offset):
        raise RuntimeError(f"upload of {part['file']} failed")
    cf.high_level_commander.define_trajectory(slot + 1, offset, len(part["rows"]))


def fly(cf, mem_types, parts: list[dict], clock=time.monotonic, sleep=time.sleep) -> list[str]:
    """Flies the parts back to back; returns what went late (empty when on time)."""
    late = []
    hlc = cf.high_level_commander
    upload(cf, mem_types, parts[0], 0)
    t0 = clock()
    for k, part in enumerate(parts):
        wait = t0 + part["t_start"] - parts[0]["t_start"] - clock()
        if wait > 0:
            sleep(wait)
        hlc.start_trajectory(k % 2 + 1, time_scale=1.0, relative=False)
        if k + 1 < len(parts):
            upload(cf, mem_types, parts[k + 1], (k + 1) % 2)
            ends = t0 + part["t_start"] + part["duration"] - parts[0]["t_start"]
            if clock() > ends:
                late.append(f"part {k + 1} was uploaded after part {k} ended")
    return late


class MemTypes:
    """cflib's trajectory types, bundled so that a test can pass its own."""

    def __init__(self, Poly, Poly4D, TYPE_TRAJ):
        self.Poly, self.Poly4D, self.TYPE_TRAJ = Poly, Poly4D, TYPE_TRAJ

    def __iter__(self):
        return iter((self.Poly, self.Poly4D))


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__.splitlines()[2], file=sys.stderr)
        return 2
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.mem import MemoryElement, Poly, Poly4D
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    parts = plan_parts(Path(sys.argv[2]))
    cflib.crtp.init_drivers()
    with SyncCrazyflie(sys.argv[1], cf=Crazyflie(rw_cache="./cache")) as scf:
        late = fly(scf.cf, MemTypes(Poly, Poly4D, MemoryElement.TYPE_TRAJ), parts)
    for line in late:
        print(line, file=sys.stderr)
    return 1 if late else 0


if __name__ == "__main__":
    sys.exit(main())
