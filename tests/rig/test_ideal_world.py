"""The `ideal` profile is the first simulated world, byte for byte.

`data/ideal_payloads_cc6566c.json` holds, per trial and topic, the sha256 of every
message's log time, publish time and payload as the simulator at commit cc6566c (before
the realistic world) recorded them on this rig with these seeds.
"""

import hashlib
import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from protocols import start_session
from rig.config import RigFile, parse_rig
from tests.quickrig import QUICK_TEXT

REFERENCE = Path(__file__).parent / "data" / "ideal_payloads_cc6566c.json"
BUILTIN = QUICK_TEXT.split("\n[pull]")[0]
IDEAL = BUILTIN + '\n[sim]\nprofile = "ideal"\n'


def digests(path) -> dict[str, str]:
    out: dict[str, hashlib._Hash] = {}
    with open(path, "rb") as f:
        for _, channel, m in make_reader(f).iter_messages(log_time_order=False):
            h = out.setdefault(channel.topic, hashlib.sha256())
            h.update(m.log_time.to_bytes(8, "little"))
            h.update(m.publish_time.to_bytes(8, "little"))
            h.update(m.data)
    return {k: v.hexdigest() for k, v in sorted(out.items())}


def record(tmp_path, text: str, protocol: str, n: int, seed: int):
    rig = RigFile(parse_rig(text, "test rig"), "test rig", "")
    prepared = start_session(protocol, n, rig=rig, seed=seed, out=tmp_path)
    prepared.run()
    return [digests(f) for f in prepared.session.trial_files()]


@pytest.mark.parametrize("protocol,n,seed", [("pick", 2, 11), ("slip", 2, 5)])
def test_the_ideal_profile_records_what_the_first_world_recorded(tmp_path, protocol, n, seed):
    reference = json.loads(REFERENCE.read_text())[f"{protocol}-{seed}"]
    assert record(tmp_path, IDEAL, protocol, n, seed) == reference


def test_the_realistic_world_is_not_the_ideal_one(tmp_path):
    reference = json.loads(REFERENCE.read_text())["pick-11"]
    realistic = record(tmp_path, BUILTIN, "pick", 1, 11)[0]
    assert realistic["/board"] != reference[0]["/board"]
