"""`rig label serve`: what a trial costs the page against just reading its file.

Records a simulated `pick` session (4 trials, seed 11) in a temporary folder, labels it,
then times, in the same run:

- read (the baseline): `read_trial` of each trial file, the decode the page needs anyway;
- API, first look: a fresh `ReviewApp`'s answer for the trial, read and JSON included;
- API, again: the same app's answer once the trial is in its cache;
- page load: headless Chromium from `goto(url)` to the first trial drawn and ready;
- next trial: the → key to the next trial drawn and ready (each trial seen first time).

It also gives the size of what ships (the page's files) and of each trial's JSON, and
with `--screenshot PATH` saves the page as the README shows it.

    .venv/bin/python bench/bench_review.py [--repeat 5] [--screenshot docs/images/label-serve.png]
"""

import argparse
import json
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

from datasets.labelling import label_session
from datasets.review.api import ReviewApp, dumps
from datasets.review.server import ReviewServer, static_files
from datasets.trialdata import read_trial
from protocols import start_session

RESULTS = Path(__file__).parent / "results"
CHROMIUM = "/usr/bin/chromium"
# the flags of tests/datasets/test_review_browser.py: nothing reaches for the network
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def timed(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def measure_api(session: Path, trials: list[int], repeat: int) -> dict:
    rows = {}
    for n in trials:
        path = session / f"trial-{n:04d}.mcap"
        read_s, _ = timed(lambda path=path: read_trial(path), repeat)
        cold_s, body = timed(lambda n=n: dumps(ReviewApp(session).trial(n)), repeat)
        app = ReviewApp(session)
        app.trial(n)
        warm_s, _ = timed(lambda n=n, app=app: dumps(app.trial(n)), repeat)
        rows[n] = {
            "read_s": read_s,
            "api_first_s": cold_s,
            "api_cached_s": warm_s,
            "api_first_over_read": cold_s / read_s,
            "json_bytes": len(body),
            "board_samples": len(json.loads(body)["timelines"]["board"]),
        }
    return rows


def measure_browser(session: Path, trials: list[int], screenshot: Path | None) -> dict:
    from playwright.sync_api import sync_playwright

    server = ReviewServer(ReviewApp(session, reviewer="Ada"))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    out: dict = {"next_trial_s": []}
    try:
        with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
            context = p.chromium.launch_persistent_context(
                profile,
                executable_path=CHROMIUM,
                args=CHROMIUM_ARGS,
                headless=True,
                viewport={"width": 1600, "height": 1000},
            )
            page = context.new_page()
            start = time.perf_counter()
            page.goto(server.url)
            page.wait_for_selector('body[data-state="ready"][data-trial="1"]')
            out["page_load_s"] = time.perf_counter() - start
            for n in trials[1:]:
                start = time.perf_counter()
                page.keyboard.press("ArrowRight")
                page.wait_for_selector(f'body[data-state="ready"][data-trial="{n}"]')
                out["next_trial_s"].append(time.perf_counter() - start)
            if screenshot is not None:
                # the README shows a trial with a slip, if the session has one
                slipped = [t["trial"] for t in server.app.session()["trials"] if t.get("slips")]
                shown = (slipped or [1])[0]
                page.goto(f"{server.url}&trial={shown}")
                page.wait_for_selector(f'body[data-state="ready"][data-trial="{shown}"]')
                labels = page.evaluate("rigReview.edits()")
                at = sum(labels["slips_s"][0]) / 2 if labels["slips_s"] else 2.0
                x = page.evaluate("(s) => rigReview.xOfSeconds(s)", at)
                page.mouse.move(x, page.evaluate("rigReview.panelY(2)"))
                for _ in range(4):  # zoomed in around the slip, as a reviewer looks at one
                    page.mouse.wheel(0, -100)
                page.wait_for_timeout(100)
                x = page.evaluate("(s) => rigReview.xOfSeconds(s)", at)
                page.mouse.click(x, page.evaluate("rigReview.laneY()"))  # select the slip
                page.mouse.move(x, page.evaluate("rigReview.panelY(2)"))
                page.wait_for_function(
                    "document.getElementById('frame').dataset.frame === "
                    "document.getElementById('cursor-readout').dataset.frame"
                )
                screenshot.parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(screenshot))
            context.close()
    finally:
        server.shutdown()
        thread.join(timeout=5)
        server.close()
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--screenshot", type=Path)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = start_session("pick", 4, seed=11, out=Path(tmp))
        run.run()
        session = Path(run.session.path)
        label_session(session)
        trials = [1, 2, 3, 4]
        api = measure_api(session, trials, args.repeat)
        browser = (
            measure_browser(session, trials, args.screenshot)
            if Path(CHROMIUM).exists()
            else {"skipped": f"{CHROMIUM} is not installed"}
        )
    shipped = {name: len(data) for name, data in static_files().items()}
    result = {"api": api, "browser": browser, "shipped_bytes": shipped}
    result["shipped_total_bytes"] = sum(shipped.values())
    heads = (("trial", 5), ("read s", 8), ("API first s", 12), ("ratio", 6), ("cached s", 9))
    print(" ".join(f"{h:>{w}}" for h, w in heads), f"{'JSON kB':>8}")
    for n, row in api.items():
        print(
            f"{n:>5} {row['read_s']:8.3f} {row['api_first_s']:12.3f} "
            f"{row['api_first_over_read']:6.2f} {row['api_cached_s']:9.3f} "
            f"{row['json_bytes'] / 1e3:8.0f}"
        )
    if "page_load_s" in browser:
        nexts = ", ".join(f"{s:.2f}" for s in browser["next_trial_s"])
        print(f"page load {browser['page_load_s']:.2f} s; next trial {nexts} s")
    else:
        print(f"browser: {browser['skipped']}")
    print(f"shipped: {result['shipped_total_bytes']} bytes in {len(shipped)} files")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "review.json").write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
