"""Independent bag readers for the tests: the ``rosbags`` library (pure Python, its own
rosbag2 metadata parser, MCAP reader, CDR decoder and Jazzy type store) and, when Node.js is
present, Foxglove's JavaScript libraries (``@mcap/core`` + ``@foxglove/rosmsg`` +
``@foxglove/rosmsg2-serialization``).  Neither shares code with ``wbt_ros.bags``.
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from wbt_ros.bags.mcap_io import read_bag

REPO_ROOT = Path(__file__).resolve().parents[1]
#: The npm packages Foxglove's own tools read MCAP/ROS 2 bags with.
FOXGLOVE_PACKAGES = ("@mcap/core@2", "@foxglove/rosmsg@5", "@foxglove/rosmsg2-serialization@3")
#: Git-ignored cache for the npm install (outside the repo when WBT_NPM_CACHE is set).
NPM_DIR = Path(os.environ.get("WBT_NPM_DIR", REPO_ROOT / ".cache" / "foxglove-js"))


def plain(value):
    """A decoded message (rosbags dataclass, mcap_ros2 object, numpy array) as plain Python."""
    if hasattr(value, "tolist"):
        return plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, bytes):
        return list(value)
    if dataclasses.is_dataclass(value):  # rosbags: message constants are UPPER_CASE (ROS naming rule), fields not
        return {
            f.name: plain(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if f.name != "__msgtype__" and not f.name.isupper()
        }
    if hasattr(value, "__slots__") and not isinstance(value, (str, int, float)):
        return {k: plain(getattr(value, k)) for k in value.__slots__}
    return value


def _same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b  # the same CDR bytes decoded twice
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def rosbags_typestore():
    """rosbags' own copy of the Jazzy interfaces, plus our wbt_msgs parsed by rosbags from the
    interface package's .msg files (not from our schema text)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted((REPO_ROOT / "interfaces" / "wbt_msgs" / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"wbt_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def rosbags_messages(path: Path) -> tuple[list[tuple[str, str, int, object]], dict]:
    """Every message of a bag folder via ``rosbags``: (topic, type, log time, decoded), and the
    per-topic type hash and QoS it read from metadata.yaml."""
    from rosbags.rosbag2 import Reader

    store = rosbags_typestore()
    out, topics = [], {}
    with Reader(path) as reader:
        for conn in reader.connections:
            topics[conn.topic] = {
                "type": conn.msgtype,
                "digest": conn.digest,
                "count": conn.msgcount,
                "qos": conn.ext.offered_qos_profiles,
            }
        for conn, timestamp, raw in reader.messages():
            out.append((conn.topic, conn.msgtype, timestamp, store.deserialize_cdr(raw, conn.msgtype)))
    return out, topics


def assert_rosbags_reads_like_us(path: Path) -> int:
    """``rosbags`` opens the folder, decodes every message, and agrees with our reader on each
    one and on the metadata (type hashes also checked against rosbags' own RIHS01)."""
    store = rosbags_typestore()
    theirs, topics = rosbags_messages(path)
    ours = read_bag(path)
    assert len(theirs) == len(ours.messages), path
    for (topic, type_name, log_time, value), mine in zip(sorted(theirs, key=lambda m: m[2]), ours.messages):
        assert (topic, type_name, log_time) == (mine.topic, mine.type_name, mine.log_time), path
        assert _same(plain(value), plain(mine.value)), (path, topic, plain(value), plain(mine.value))
    assert set(topics) == set(ours.topics), path
    for topic, info in topics.items():
        assert info["digest"] == ours.topics[topic].metadata["topic_type_hash"] == store.hash_rihs01(info["type"])
        assert info["count"] == sum(1 for m in ours.messages if m.topic == topic)
        assert info["qos"] == _our_qos(ours.topics[topic].metadata["offered_qos_profiles"]), (path, topic)
    return len(theirs)


def _our_qos(text: str) -> list:
    """Our channel's offered_qos_profiles YAML as rosbags' Qos tuples (what its reader gives)."""
    import yaml
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    enums = {
        "history": QosHistory,
        "reliability": QosReliability,
        "durability": QosDurability,
        "liveliness": QosLiveliness,
    }
    out = []
    for p in yaml.safe_load(text) or []:
        fields = {k: enums[k][v.upper()] if k in enums else v for k, v in p.items()}
        for k in ("deadline", "lifespan", "liveliness_lease_duration"):
            fields[k] = QosTime(fields[k]["sec"], fields[k]["nsec"])
        out.append(Qos(**fields))
    return out


# --- Foxglove's JavaScript libraries ----------------------------------------------------------

FOXGLOVE_SCRIPT = r"""
const fs = require("fs");
const { McapIndexedReader } = require("@mcap/core");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");

class FileReadable {
  constructor(buf) { this.buf = buf; }
  async size() { return BigInt(this.buf.length); }
  async read(offset, length) { return this.buf.subarray(Number(offset), Number(offset + length)); }
}
const plain = (v) => {
  if (typeof v === "bigint") return Number(v);
  if (ArrayBuffer.isView(v)) return Array.from(v, plain);
  if (Array.isArray(v)) return v.map(plain);
  if (v && typeof v === "object") { const o = {}; for (const k of Object.keys(v)) o[k] = plain(v[k]); return o; }
  return v;
};
(async () => {
  const out = {};
  for (const path of process.argv.slice(2)) {
    const reader = await McapIndexedReader.Initialize({ readable: new FileReadable(fs.readFileSync(path)) });
    const readers = new Map();
    for (const [id, ch] of reader.channelsById) {
      const schema = reader.schemasById.get(ch.schemaId);
      const defs = parse(new TextDecoder().decode(schema.data), { ros2: true });
      readers.set(id, new MessageReader(defs));
    }
    const messages = [];
    for await (const m of reader.readMessages()) {
      const ch = reader.channelsById.get(m.channelId);
      messages.push([ch.topic, String(m.logTime), plain(readers.get(m.channelId).readMessage(m.data))]);
    }
    const channels = {};
    for (const ch of reader.channelsById.values()) channels[ch.topic] = Object.fromEntries(ch.metadata);
    const meta = {};
    for await (const rec of reader.readMetadata()) meta[rec.name] = Object.fromEntries(rec.metadata);
    out[path] = { messages, channels, metadata: meta, profile: reader.header.profile };
  }
  process.stdout.write(JSON.stringify(out));
})().catch((e) => { console.error(String(e && e.stack || e)); process.exit(1); });
"""


def foxglove_reader() -> Path:
    """The installed Foxglove libraries' directory (npm install, cached); skip without node/npm."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if not node or not npm:
        pytest.skip("node/npm not found: Foxglove's JS libraries cannot be run here")
    NPM_DIR.mkdir(parents=True, exist_ok=True)
    # one install at a time: two xdist workers (test_bags_interop, test_bags_node_outputs) both
    # found no install in a fresh clone and ran npm in the same folder at once, and one of them
    # then read a node_modules the other was rewriting ("Cannot find module '@mcap/core'")
    with open(NPM_DIR / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        _install_foxglove(npm)
        script = NPM_DIR / "read_bags.js"
        if not script.exists() or script.read_text() != FOXGLOVE_SCRIPT:
            script.write_text(FOXGLOVE_SCRIPT)
    return NPM_DIR


def _install_foxglove(npm: str) -> None:
    """npm install of FOXGLOVE_PACKAGES into NPM_DIR unless its stamp says they are there (the
    caller holds the folder's lock)."""
    stamp = NPM_DIR / ".installed"
    if not stamp.exists() or stamp.read_text() != " ".join(FOXGLOVE_PACKAGES):
        (NPM_DIR / "package.json").write_text('{"name": "wbt-foxglove-check", "private": true}\n')
        result = subprocess.run(
            [npm, "install", "--no-audit", "--no-fund", "--silent", *FOXGLOVE_PACKAGES],
            cwd=NPM_DIR,
            capture_output=True,
            text=True,
            timeout=600,
        )
        if result.returncode != 0:
            if os.environ.get("CI"):
                raise AssertionError(f"npm install of {FOXGLOVE_PACKAGES} failed:\n{result.stderr}")
            pytest.skip(f"npm install of Foxglove's libraries failed (offline?): {result.stderr.strip()[-300:]}")
        stamp.write_text(" ".join(FOXGLOVE_PACKAGES))


def foxglove_read(files: list[Path]) -> dict:
    directory = foxglove_reader()
    result = subprocess.run(
        ["node", str(directory / "read_bags.js"), *(str(Path(f).resolve()) for f in files)],
        cwd=directory,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)
