"""Record the same seeded trials with two commits and compare their payloads topic by topic.

    .venv/bin/python bench/compare_payloads.py --before 84a178f            # against this tree
    .venv/bin/python bench/compare_payloads.py --before A --after B --protocol slip pick
    .venv/bin/python bench/compare_payloads.py --before 84a178f --after-profile ideal

Each side runs `rig run --protocol P --n N --seed S --headless` on the built-in simulated
rig (or `--rig FILE`) from its own checkout (a temporary `git worktree` for a commit, or
this working tree for `--after .`), with this virtual environment's packages. The trial
files are then read with the mcap library alone — not with the suite's own reader, which
is one of the things being compared — and every message of every topic is compared:
count, log time, publish time and the payload bytes. Metadata records and attachments
are listed where they differ (a session uid, a commit and versions always do).

Exit 0 when every topic of every trial is identical, 1 otherwise.
"""

import argparse
import os
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

from mcap.reader import make_reader

REPO = Path(__file__).resolve().parents[1]
# the CLI's entry point, newest layout first: the commit decides which one it has
_RUN = """
import sys
for module in ("rig_suite.cli", "rig.cli"):
    try:
        main = __import__(module, fromlist=["main"]).main
        break
    except ImportError:
        continue
sys.exit(main(sys.argv[1:]))
"""


def _checkout(rev: str, parent: Path) -> Path:
    """A tree of `rev`: this working tree for '.', else a detached worktree under parent."""
    if rev == ".":
        return REPO
    path = parent / f"tree-{rev.replace('/', '_')}"
    subprocess.run(
        ["git", "-C", str(REPO), "worktree", "add", "--detach", "-q", str(path), rev], check=True
    )
    return path


def _profile_rig(tree: Path, profile: str, parent: Path) -> str:
    """The built-in simulated rig of `tree` with `[sim] profile` set: a rig file's path."""
    text = (tree / "rig" / "rigs" / "sim.toml").read_text() + f'\n[sim]\nprofile = "{profile}"\n'
    path = parent / f"sim-{profile}.toml"
    path.write_text(text)
    return str(path)


def _record(tree: Path, out: Path, protocol: str, n: int, seed: int, rig: str | None) -> Path:
    """Run the CLI of `tree` and return the session folder it made."""
    source = tree / "src" if (tree / "src" / "rig").is_dir() else tree  # the layout of that commit
    env = {**os.environ, "PYTHONPATH": str(source), "CI": "1", "COLUMNS": "120"}
    args = ["run", "--protocol", protocol, "--n", str(n), "--seed", str(seed), "--headless"]
    args += ["--out", str(out)] + (["--rig", rig] if rig else [])
    done = subprocess.run(
        [sys.executable, "-c", _RUN, *args], env=env, capture_output=True, text=True, cwd=tree
    )
    if done.returncode != 0:
        sys.exit(f"recording with {tree} failed:\n{done.stdout}\n{done.stderr}")
    (session,) = [p for p in out.iterdir() if (p / "session.json").exists()]
    return session


def _messages(path: Path) -> dict[str, list[tuple[int, int, bytes]]]:
    topics: dict[str, list[tuple[int, int, bytes]]] = defaultdict(list)
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            topics[channel.topic].append((message.log_time, message.publish_time, message.data))
    return topics


def _records(path: Path) -> tuple[dict[str, dict[str, str]], dict[str, bytes]]:
    with open(path, "rb") as f:
        reader = make_reader(f)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    return metadata, attachments


def compare_trial(before: Path, after: Path) -> list[str]:
    """One line per topic, and per metadata key that differs; empty topics list when equal."""
    lines, a, b = [], _messages(before), _messages(after)
    for topic in sorted(set(a) | set(b)):
        x, y = a.get(topic, []), b.get(topic, [])
        same = x == y
        first = next((i for i, (p, q) in enumerate(zip(x, y, strict=False)) if p != q), None)
        detail = "" if same else f"  (counts {len(x)} vs {len(y)}, first difference at {first})"
        lines.append(
            f"  {topic:<16} {len(x):>6} messages  {'identical' if same else 'DIFFER'}{detail}"
        )
    (meta_a, att_a), (meta_b, att_b) = _records(before), _records(after)
    for name in sorted(set(meta_a) | set(meta_b)):
        ra, rb = meta_a.get(name, {}), meta_b.get(name, {})
        keys = sorted(k for k in set(ra) | set(rb) if ra.get(k) != rb.get(k))
        if keys:
            lines.append(f"  metadata {name}: differs in {', '.join(keys)}")
    for name in sorted(set(att_a) | set(att_b)):
        if att_a.get(name) != att_b.get(name):
            lines.append(f"  attachment {name}: differs")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--before", required=True, help="commit recorded first")
    p.add_argument("--after", default=".", help="commit recorded second ('.': this tree)")
    p.add_argument("--protocol", nargs="+", default=["slip", "pick"])
    p.add_argument("--n", type=int, default=3, help="trials per protocol (3)")
    p.add_argument("--seed", type=int, default=7, help="session seed (7)")
    p.add_argument("--rig", help="rig file for both sides (default: the built-in simulated rig)")
    p.add_argument(
        "--after-profile",
        help="record the after side with this [sim] profile of its built-in rig (e.g. ideal: "
        "the first world, for a before-commit that has no profiles)",
    )
    args = p.parse_args(argv)
    differ = 0
    with tempfile.TemporaryDirectory(prefix="compare-payloads-") as tmp:
        tmp_path = Path(tmp)
        trees = {
            side: _checkout(rev, tmp_path)
            for side, rev in (("before", args.before), ("after", args.after))
        }
        try:
            for protocol in args.protocol:
                sessions = {}
                for side, tree in trees.items():
                    out = tmp_path / f"{side}-{protocol}"
                    out.mkdir()
                    rig = args.rig
                    if side == "after" and args.after_profile:
                        rig = _profile_rig(tree, args.after_profile, tmp_path)
                    sessions[side] = _record(tree, out, protocol, args.n, args.seed, rig)
                print(f"{protocol}, seed {args.seed}: {args.before} vs {args.after}")
                for k in range(1, args.n + 1):
                    name = f"trial-{k:04d}.mcap"
                    lines = compare_trial(sessions["before"] / name, sessions["after"] / name)
                    differ += sum("DIFFER" in line for line in lines)
                    print(f" {name}")
                    print("\n".join(lines))
        finally:
            for rev, tree in zip((args.before, args.after), trees.values(), strict=True):
                if rev != ".":
                    subprocess.run(
                        ["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)]
                    )
    print("every topic of every trial identical" if not differ else f"{differ} topics differ")
    return 0 if not differ else 1


if __name__ == "__main__":
    sys.exit(main())
