"""Tests examples/fly_parts.py against a fake Crazyflie link: no radio, no cflib.

Usage: python tests/python/test_fly_parts.py PATH/TO/flyknot

Exports the canopy's parts (`--format crazyflie --max-pieces 15`) and flies each vehicle's on a
fake Crazyflie whose trajectory memory is 4096 bytes and whose clock is simulated (each upload
takes 0.3 s). Checks that every part is started at its manifest time from the memory it was
uploaded to, that no upload ever writes into the slot of the part flying, that everything fits
the memory, that nothing is late, and that parts of more than 15 pieces are refused before
take-off. Exits non-zero on the first failure.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples"))
import fly_parts  # noqa: E402

UPLOAD_S = 0.3
MEMORY_BYTES = 4096


class Clock:
    def __init__(self):
        self.t = 0.0

    def now(self):
        return self.t

    def sleep(self, dt):
        self.t += max(dt, 0.0)


class Poly:
    def __init__(self, values):
        assert len(values) == 8
        self.values = list(values)


class Poly4D:
    def __init__(self, duration, x, y, z, yaw):
        self.row = [duration, *x.values, *y.values, *z.values, *yaw.values]


class TrajectoryMemory:
    def __init__(self, cf):
        self.cf, self.trajectory, self.slots = cf, [], {}

    def write_data_sync(self, start_addr=0):
        size = len(self.trajectory) * fly_parts.PIECE_BYTES
        assert start_addr + size <= MEMORY_BYTES, f"{start_addr} + {size} bytes past the memory"
        flying = self.cf.flying_slot()
        assert flying is None or flying * fly_parts.SLOT_PIECES * fly_parts.PIECE_BYTES != start_addr, (
            f"upload into the slot at {start_addr} while it flies"
        )
        self.slots[start_addr] = [p.row for p in self.trajectory]
        self.cf.clock.sleep(UPLOAD_S)
        return True


class Mem:
    def __init__(self, memory):
        self.memory = memory

    def get_mems(self, kind):
        assert kind == "TRAJ"
        return [self.memory]


class Commander:
    def __init__(self, cf):
        self.cf, self.defined, self.started = cf, {}, []

    def define_trajectory(self, trajectory_id, offset, n_pieces):
        self.defined[trajectory_id] = (offset, n_pieces)

    def start_trajectory(self, trajectory_id, time_scale=1.0, relative=False):
        assert time_scale == 1.0 and not relative
        offset, n = self.defined[trajectory_id]
        rows = self.cf.memory.slots[offset][:n]
        self.started.append((self.cf.clock.now(), trajectory_id, rows))


class FakeCrazyflie:
    def __init__(self, clock):
        self.clock = clock
        self.memory = TrajectoryMemory(self)
        self.mem = Mem(self.memory)
        self.high_level_commander = Commander(self)

    def flying_slot(self):
        """The slot of the part flying now: the last one started, until its end."""
        if not self.high_level_commander.started:
            return None
        t, trajectory_id, rows = self.high_level_commander.started[-1]
        return trajectory_id - 1 if self.clock.now() < t + sum(r[0] for r in rows) else None


def check(flyknot: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "parts"
        design = ROOT / "designs/canopy.json"
        subprocess.run(
            [flyknot, "export", str(design), "--out", str(out), "--format", "crazyflie", "--max-pieces", "15"],
            check=True,
            capture_output=True,
        )
        folders = sorted(p for p in out.iterdir() if p.is_dir())
        assert folders, "no vehicle folders"
        for folder in folders:
            parts = fly_parts.plan_parts(folder)
            assert len(parts) >= 2, f"{folder.name}: {len(parts)} part(s) do not exercise the slots"
            clock = Clock()
            cf = FakeCrazyflie(clock)
            late = fly_parts.fly(
                cf, fly_parts.MemTypes(Poly, Poly4D, "TRAJ"), parts, clock=clock.now, sleep=clock.sleep
            )
            assert late == [], late
            started = cf.high_level_commander.started
            assert len(started) == len(parts)
            t_first = started[0][0]
            for k, ((t, trajectory_id, rows), part) in enumerate(zip(started, parts)):
                assert abs((t - t_first) - part["t_start"]) < 1e-9, f"part {k} at {t - t_first}"
                assert trajectory_id == k % 2 + 1
                assert rows == part["rows"], f"part {k} flew other pieces"
            print(f"ok   {folder.name}: {len(parts)} parts flown back to back from two memory slots")
        # A 31-piece part does not fit a slot: refused before take-off.
        wide = Path(tmp) / "wide"
        subprocess.run(
            [flyknot, "export", str(design), "--out", str(wide), "--format", "crazyflie"],
            check=True,
            capture_output=True,
        )
        try:
            fly_parts.plan_parts(sorted(p for p in wide.iterdir() if p.is_dir())[0])
        except ValueError as e:
            assert "--max-pieces 15" in str(e), e
            print("ok   a part of more than 15 pieces is refused before take-off")
        else:
            raise AssertionError("a 31-piece part was accepted")


if __name__ == "__main__":
    check(sys.argv[1])
    print("fly_parts passed")
