#!/usr/bin/env python3
"""A ROS 2 subscriber of `fnnpid bridge --ros2`, written from rmw_zenoh's
docs/design.md alone (no ROS 2, no rmw_zenoh): Zenoh 1.10 for the transport,
rosbags for the type hashes (RIHS01) and the CDR decoding.

It listens on one loopback endpoint (the bridge connects to it, as it would to
a router), subscribes to the five topics' key expressions
`<domain>/<topic>/<type name>/<type hash>` and to the liveliness tokens
`@ros2_lv/<domain>/**`, and keeps every sample with its attachment until the
bridge's node token is withdrawn. Then it checks what the document promises
and prints one JSON line: counts, sequence numbers, rate, tokens, errors.

    python3 python/ros2_listen.py --listen tcp/127.0.0.1:7500 --domain 0

Exit status 0 when no check failed, 1 otherwise, 2 on a missing package.
"""

import argparse
import json
import re
import sys
import threading
import time
from pathlib import Path

try:
    import zenoh
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
except ImportError as e:  # the Rust test tells a missing package from a failure
    print(f"missing python package: {e}", file=sys.stderr, flush=True)
    sys.exit(2)

# (topic, ROS type) of what the bridge publishes.
TOPICS = [
    ("/joint_states", "sensor_msgs/msg/JointState"),
    ("/contact_wrench", "geometry_msgs/msg/WrenchStamped"),
    ("/fnnpid/state", "fnnpid_msgs/msg/PlantState"),
    ("/fnnpid/command", "fnnpid_msgs/msg/JointCommand"),
    ("/fnnpid/telemetry", "fnnpid_msgs/msg/Telemetry"),
]
ADMIN_SPACE = "@ros2_lv"
# <reliability>:<durability>:<history>,<depth>:<deadline>:<lifespan>:<liveliness>
QOS = re.compile(r"^\d*:\d*:\d*,\d*:\d*,\d*:\d*,\d*:\d*,\d*,\d*$")


def dds_type_name(ros_type):
    """`pkg/msg/Type` as declared in DDS: `pkg::msg::dds_::Type_`."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def mangle(name):
    """Each `/` replaced by `%` (`%` alone for an empty name)."""
    return name.replace("/", "%") or "%"


def typestore(msg_dir):
    """Jazzy's types plus fnnpid_msgs from its .msg files."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    for path in sorted(Path(msg_dir).glob("*.msg")):
        ts.register(get_types_from_msg(path.read_text(), f"fnnpid_msgs/msg/{path.stem}"))
    return ts


def attachment(raw):
    """(sequence number, source timestamp ns, gid) of an attachment: i64 LE,
    i64 LE, one byte of GID length (16), the GID; None if malformed."""
    if raw is None or len(raw) != 33 or raw[16] != 16:
        return None
    seq = int.from_bytes(raw[0:8], "little", signed=True)
    stamp = int.from_bytes(raw[8:16], "little", signed=True)
    return seq, stamp, raw[17:33].hex()


def check_topic(name, samples, errors, t0_ns, t1_ns):
    """The attachments of one topic: well formed, sequence +1 each, one GID,
    source timestamps within the listener's own run."""
    atts = [attachment(a) for _, a in samples]
    bad = sum(1 for a in atts if a is None)
    if bad:
        errors.append(f"{name}: {bad} of {len(atts)} samples without a well-formed attachment")
    atts = [a for a in atts if a is not None]
    seqs = [a[0] for a in atts]
    jumps = [(a, b) for a, b in zip(seqs, seqs[1:]) if b != a + 1]
    if jumps:
        errors.append(f"{name}: sequence numbers not continuous: {jumps[:5]}")
    gids = sorted({a[2] for a in atts})
    if len(gids) > 1:
        errors.append(f"{name}: {len(gids)} GIDs")
    late = [a[1] for a in atts if not t0_ns - 60e9 <= a[1] <= t1_ns + 60e9]
    if late:
        errors.append(f"{name}: source timestamps outside the run: {late[:3]}")
    return {
        "count": len(samples),
        "seq_first": seqs[0] if seqs else None,
        "seq_last": seqs[-1] if seqs else None,
        "gid": gids[0] if gids else None,
    }


def check_tokens(domain, events, hashes, errors):
    """The node's and the publishers' tokens, as the Graph Cache section
    writes them; each one declared, and withdrawn at the end."""
    put = [k for kind, k in events if kind == "put"]
    gone = {k for kind, k in events if kind == "delete"}
    nodes = [k.split("/") for k in put if k.split("/")[5:6] == ["NN"]]
    out = {"node": None, "publishers": {}, "withdrawn": False}
    if len(nodes) != 1:
        errors.append(f"node tokens: {len(nodes)} ({put})")
        return out
    node = nodes[0]
    if len(node) != 9 or node[0] != ADMIN_SPACE or node[1] != str(domain) or node[3] != node[4]:
        errors.append(f"node token: {'/'.join(node)}")
    out["node"] = "/".join(node)
    withdrawn = out["node"] in gone
    for topic, ros_type in TOPICS:
        want = [mangle(topic), dds_type_name(ros_type), hashes[topic]]
        found = [k for k in put if k.split("/")[5:6] == ["MP"] and k.split("/")[9:12] == want]
        if len(found) != 1:
            errors.append(f"{topic}: {len(found)} publisher tokens with {want}")
            continue
        p = found[0].split("/")
        if len(p) != 13 or p[:4] != node[:4] or p[6:9] != node[6:9] or not QOS.match(p[12]):
            errors.append(f"{topic}: publisher token {found[0]} (node {out['node']})")
        out["publishers"][topic] = found[0]
        withdrawn = withdrawn and found[0] in gone
    out["withdrawn"] = withdrawn
    if not withdrawn:
        errors.append("the tokens were not all withdrawn at the end")
    return out


def decode(ts, ros_type, samples, errors, name):
    out = []
    for payload, _ in samples:
        try:
            out.append(ts.deserialize_cdr(payload, ros_type))
        except Exception as e:  # noqa: BLE001 (a decoding failure is a finding)
            errors.append(f"{name}: CDR does not decode: {e}")
            break
    return out


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def check_content(msgs, errors):
    """JointState k, WrenchStamped k and PlantState k come from one state."""
    js, wr, st = msgs["/joint_states"], msgs["/contact_wrench"], msgs["/fnnpid/state"]
    ticks = [int(s.tick) for s in st]
    gaps = [(a, b) for a, b in zip(ticks, ticks[1:]) if b != a + 1]
    if gaps:
        errors.append(f"/fnnpid/state: ticks not consecutive: {gaps[:5]}")
    if not len(js) == len(wr) == len(st):
        errors.append(f"counts differ: {len(js)} JointState, {len(wr)} WrenchStamped, {len(st)} PlantState")
    for k, (j, w, s) in enumerate(zip(js, wr, st)):
        same = (
            list(j.name) == ["joint1", "joint2"]
            and list(j.position) == list(s.q)
            and list(j.velocity) == list(s.dq)
            and [w.wrench.force.x, w.wrench.force.y] == list(s.force)
            and stamp_ns(j.header) == stamp_ns(w.header)
            and w.header.frame_id == "world"
        )
        if not same:
            errors.append(f"sample {k} (tick {int(s.tick)}): JointState/WrenchStamped/PlantState disagree")
            break
    stamps = [stamp_ns(j.header) for j in js]
    back = sum(1 for a, b in zip(stamps, stamps[1:]) if b < a)
    if back:
        errors.append(f"/joint_states: {back} header stamps go back")
    period = (stamps[-1] - stamps[0]) / (len(stamps) - 1) / 1e6 if len(stamps) > 1 else None
    return {
        "joint_states": {"count": len(js), "period_ms": period},
        "state_ticks": {"first": ticks[0] if ticks else None, "last": ticks[-1] if ticks else None},
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--listen", required=True, help="loopback endpoint, e.g. tcp/127.0.0.1:7500")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the end")
    here = Path(__file__).resolve().parent
    ap.add_argument("--msg-dir", default=str(here.parent / "tools/ros2msg/msg"))
    args = ap.parse_args()

    ts = typestore(args.msg_dir)
    hashes = {topic: ts.hash_rihs01(ros_type) for topic, ros_type in TOPICS}
    conf = zenoh.Config.from_json5(json.dumps({
        "mode": "peer",
        "listen": {"endpoints": [args.listen]},
        "connect": {"endpoints": []},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    }))
    samples = {topic: [] for topic, _ in TOPICS}
    events = []
    node_gone = threading.Event()
    t0 = time.time_ns()

    def on_token(sample):
        kind = "put" if sample.kind == zenoh.SampleKind.PUT else "delete"
        key = str(sample.key_expr)
        events.append((kind, key))
        if kind == "delete" and key.split("/")[5:6] == ["NN"]:
            node_gone.set()

    with zenoh.open(conf) as session:
        keys = {}
        lv = session.liveliness().declare_subscriber(f"{ADMIN_SPACE}/{args.domain}/**", on_token, history=True)
        subs = []
        # /fnnpid/state last: a bridge seeing its subscriber has seen them all.
        for topic, ros_type in TOPICS[::-1]:
            key = f"{args.domain}/{topic.lstrip('/')}/{dds_type_name(ros_type)}/{hashes[topic]}"
            keys[topic] = key
            sink = samples[topic]

            def on_sample(sample, sink=sink):
                att = sample.attachment
                sink.append((sample.payload.to_bytes(), None if att is None else att.to_bytes()))

            subs.append(session.declare_subscriber(key, on_sample))
        print(f"ros2_listen: listening on {args.listen}, domain {args.domain}", flush=True)
        ended = node_gone.wait(args.timeout)
        time.sleep(0.5)  # samples sent before the withdrawal may be on their way
        for s in subs:
            s.undeclare()
        lv.undeclare()
    t1 = time.time_ns()

    errors = [] if ended else [f"the bridge's node token was not withdrawn within {args.timeout} s"]
    report = {"keys": keys, "hashes": hashes, "topics": {}}
    for topic, _ in TOPICS:
        report["topics"][topic] = check_topic(topic, samples[topic], errors, t0, t1)
    gids = [t["gid"] for t in report["topics"].values() if t["gid"]]
    if len(set(gids)) != len(gids):
        errors.append(f"publishers share a GID: {gids}")
    report["tokens"] = check_tokens(args.domain, list(events), hashes, errors)
    msgs = {topic: decode(ts, ros_type, samples[topic], errors, topic) for topic, ros_type in TOPICS}
    report.update(check_content(msgs, errors))
    report["errors"] = errors
    print(json.dumps(report), flush=True)
    sys.exit(1 if errors else 0)


if __name__ == "__main__":
    main()
