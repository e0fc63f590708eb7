#!/usr/bin/env python3
"""Read a run folder's recording (docs/RECORDINGS.md) with the tools people use.

    python3 python/read_recording.py RUN_DIR [--json]

* `mcap` + `mcap-ros2-support`: decodes every message of every channel of
  `RUN_DIR/run.mcap` from the `ros2msg` schemas the file carries;
* `rosbags`: opens `RUN_DIR` as a rosbag2 directory (`metadata.yaml`) and
  reads every `sensor_msgs/msg/JointState` and
  `geometry_msgs/msg/WrenchStamped` with its stock ROS 2 types.

Then it checks what a recording promises: the telemetry ticks are the ticks
of `ticks.csv`, in order, each once; `ticks_logged + ticks_lost == ticks` in
the `fnnpid.accounting` metadata, and `ticks_logged` is the number of
telemetry messages; every state has its JointState and WrenchStamped; the
rosbag2 counts equal the MCAP's. It prints one line per finding (`--json`:
one JSON object) and exits 1 when a check fails, 2 when the folder cannot
be read.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as BagReader
from rosbags.typesys import Stores, get_typestore

TELEMETRY = "/fnnpid/telemetry"
STATE = "/fnnpid/state"
COMMAND = "/fnnpid/command"
JOINT_STATES = "/joint_states"
CONTACT_WRENCH = "/contact_wrench"


def read_mcap(path: Path) -> dict:
    """Decodes every message, in file order (the order the logger took them:
    ticks increasing on each channel); returns counts, telemetry ticks,
    metadata, attachments."""
    counts: dict[str, int] = {}
    ticks: list[int] = []
    first: dict[str, object] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages(log_time_order=False):
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            first.setdefault(topic, decoded)
            if topic == TELEMETRY:
                ticks.append(int(decoded.tick))
        f.seek(0)
        reader = make_reader(f)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = [a.name for a in reader.iter_attachments()]
        profile = reader.get_header().profile
    return {
        "counts": counts,
        "ticks": ticks,
        "metadata": metadata,
        "attachments": attachments,
        "profile": profile,
        "first": first,
    }


def read_bag(folder: Path) -> dict:
    """Reads the standard types through rosbags' rosbag2 reader."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    counts: dict[str, int] = {}
    positions = 0
    forces = 0
    with BagReader(folder) as bag:
        wanted = [c for c in bag.connections if c.topic in (JOINT_STATES, CONTACT_WRENCH)]
        for conn, _stamp, raw in bag.messages(connections=wanted):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == JOINT_STATES and len(msg.position) == 2:
                positions += 1
            if conn.topic == CONTACT_WRENCH and msg.header.frame_id == "world":
                forces += 1
        meta_counts = {c.topic: c.msgcount for c in bag.connections}
    return {
        "counts": counts,
        "metadata_counts": meta_counts,
        "joint_states_with_two_positions": positions,
        "wrenches_in_world": forces,
    }


def csv_ticks(path: Path) -> list[int]:
    with path.open(newline="") as f:
        return [int(row["tick"]) for row in csv.DictReader(f)]


def check(folder: Path) -> tuple[dict, list[str]]:
    m = read_mcap(folder / "run.mcap")
    bag = read_bag(folder)
    failures: list[str] = []
    counts = m["counts"]
    acc = m["metadata"].get("fnnpid.accounting", {})
    ticks = m["ticks"]
    if m["profile"] != "ros2":
        failures.append(f"profile {m['profile']!r}, not 'ros2'")
    for topic in (STATE, COMMAND, TELEMETRY, JOINT_STATES, CONTACT_WRENCH):
        if counts.get(topic, 0) == 0:
            failures.append(f"no message on {topic}")
    try:
        total = int(acc["ticks"])
        logged = int(acc["ticks_logged"])
        lost = int(acc["ticks_lost"])
        if logged + lost != total:
            failures.append(f"logged {logged} + lost {lost} != ticks {total}")
        if logged != len(ticks):
            failures.append(f"ticks_logged {logged} != {len(ticks)} telemetry messages")
    except (KeyError, ValueError) as e:
        failures.append(f"fnnpid.accounting metadata: {e!r}")
        total = logged = lost = -1
    if ticks != sorted(set(ticks)):
        failures.append("telemetry ticks not increasing")
    csv_path = folder / "ticks.csv"
    if csv_path.exists():
        if csv_ticks(csv_path) != ticks:
            failures.append("telemetry ticks differ from ticks.csv")
    else:
        failures.append("no ticks.csv")
    for t in (JOINT_STATES, CONTACT_WRENCH):
        if counts.get(t) != counts.get(STATE):
            failures.append(f"{t}: {counts.get(t)} messages for {counts.get(STATE)} states")
        if bag["counts"].get(t) != counts.get(t):
            failures.append(f"rosbags read {bag['counts'].get(t)} on {t}, MCAP has {counts.get(t)}")
    if bag["metadata_counts"] != counts:
        failures.append(f"metadata.yaml counts {bag['metadata_counts']} != MCAP {counts}")
    if bag["joint_states_with_two_positions"] != counts.get(JOINT_STATES):
        failures.append("a JointState without two positions")
    if "scenario.toml" not in m["attachments"]:
        failures.append("no scenario.toml attachment")
    report = {
        "counts": counts,
        "ticks": total,
        "ticks_logged": logged,
        "ticks_lost": lost,
        "telemetry_messages": len(ticks),
        "first_tick": ticks[0] if ticks else None,
        "last_tick": ticks[-1] if ticks else None,
        "rosbags_counts": bag["counts"],
        "attachments": m["attachments"],
        "run": m["metadata"].get("fnnpid.run", {}),
        "failures": failures,
    }
    return report, failures


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    a = p.parse_args()
    try:
        report, failures = check(a.run_dir)
    except (OSError, ValueError) as e:
        print(f"read_recording: cannot read {a.run_dir}: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(report))
    else:
        for topic, n in sorted(report["counts"].items()):
            print(f"{topic}: {n} messages decoded")
        print(
            f"ticks {report['ticks']}: logged {report['ticks_logged']} + lost "
            f"{report['ticks_lost']}; telemetry ticks {report['first_tick']}.."
            f"{report['last_tick']}"
        )
        for topic, n in sorted(report["rosbags_counts"].items()):
            print(f"rosbags: {topic}: {n} messages")
        print(f"attachments: {', '.join(report['attachments'])}")
        for f in failures:
            print(f"FAILED: {f}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
