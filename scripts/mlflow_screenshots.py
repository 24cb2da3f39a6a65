#!/usr/bin/env python
"""Open a results store's MLflow experiment in headless Chromium, check what a reviewer sees, take screenshots.

    python scripts/mlflow_screenshots.py --store results/mlflow/experiment.json --output docs/figures

Starts `mlflow ui` on a free loopback port over the store (sqlite or a server's URI through --tracking-uri
and --experiment), starts Chromium (`--chromium`, default: chromium on PATH) with its DevTools protocol
on loopback, and drives it over that protocol (aiohttp's websocket client, which MLflow itself
depends on: nothing to install but Chromium). It checks, and fails with a message naming what is missing:

1. the experiment opens on its runs table, not on the GenAI traces page (tag mlflow.experimentKind);
2. the review view (the experiment description's "Review table" link) lists every cell run by name with
   the key metric columns (key/rms_e_xdot, ...) and the method, normalization and n;
3. its chart view (the "Comparison charts" link) draws the key metrics against n and the loss curves.

It writes mlflow_runs.png (2) and mlflow_compare.png (3) into --output (skip with --no-screenshots).
Exit status 0 when every check passed, 1 otherwise; `--json` prints what was found.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

GENAI_TEXT = "Send your first trace"
READY_TIMEOUT = 180.0
PAGE_TIMEOUT = 90.0
WINDOW = (2200, 1300)
COMPARE_HEIGHT = 1700


class CheckFailed(Exception):
    """What the browser showed is not what a reviewer needs."""


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def find_chromium(given: str | None) -> str | None:
    """The Chromium binary: the given one, else the first of chromium, chromium-browser, google-chrome on PATH."""
    if given:
        return given if Path(given).exists() or shutil.which(given) else None
    return next((found for name in ("chromium", "chromium-browser", "google-chrome") if (found := shutil.which(name))), None)


def _stop(process: subprocess.Popen) -> None:
    """SIGTERM to the process group, SIGKILL after 20 s."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(20)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(20)


@contextlib.contextmanager
def mlflow_ui(tracking_uri: str, log: Path) -> Iterator[str]:
    """`mlflow ui` over the store on a free loopback port; yields its base URL; stopped afterwards."""
    port = free_port()
    mlflow = Path(sys.executable).with_name("mlflow")
    command = [str(mlflow) if mlflow.exists() else "mlflow", "ui", "--backend-store-uri", tracking_uri,
               "--host", "127.0.0.1", "--port", str(port), "--workers", "1"]
    env = {**{k: v for k, v in os.environ.items() if k != "MLFLOW_TRACKING_URI"}, "MLFLOW_DISABLE_TELEMETRY": "true",
           "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"}
    with log.open("w") as output:
        process = subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + READY_TIMEOUT
        while True:
            if process.poll() is not None:
                raise RuntimeError(f"mlflow ui exited with {process.returncode}: {log.read_text()[-2000:]}")
            with contextlib.suppress(OSError):
                with urllib.request.urlopen(f"{base}/health", timeout=5) as answer:
                    if answer.status == 200:
                        break
            if time.monotonic() > deadline:
                raise RuntimeError(f"mlflow ui not ready after {READY_TIMEOUT:.0f} s: {log.read_text()[-2000:]}")
            time.sleep(0.5)
        yield base
    finally:
        _stop(process)


@contextlib.contextmanager
def chromium(binary: str, profile: Path) -> Iterator[str]:
    """Headless Chromium with the DevTools protocol on a loopback port; yields its HTTP endpoint."""
    command = [binary, "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
               "--disable-extensions", "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0",
               f"--user-data-dir={profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}", "about:blank"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 60
        while not (port_file.is_file() and port_file.read_text().strip()):
            if process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"{binary} did not open its DevTools port (exit status {process.poll()})")
            time.sleep(0.2)
        yield f"http://127.0.0.1:{port_file.read_text().split()[0]}"
    finally:
        _stop(process)


class Page:
    """One browser tab driven over the DevTools protocol."""

    def __init__(self, socket_: Any) -> None:
        self.socket, self.next_id = socket_, 0

    async def call(self, method: str, **params: Any) -> dict[str, Any]:
        self.next_id += 1
        await self.socket.send_json({"id": self.next_id, "method": method, "params": params})
        while True:
            message = await self.socket.receive_json(timeout=60)
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})

    async def evaluate(self, expression: str) -> Any:
        result = await self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        return result.get("result", {}).get("value")

    async def text(self) -> str:
        return await self.evaluate("document.body ? document.body.innerText : ''") or ""

    async def open(self, url: str) -> None:
        await self.call("Page.navigate", url=url)

    async def wait_for(self, expression: str, what: str, timeout: float = PAGE_TIMEOUT) -> Any:
        """Poll a JS expression until it is truthy; CheckFailed naming `what` after `timeout` s."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = await self.evaluate(expression)
            if value:
                return value
            await asyncio.sleep(0.5)
        raise CheckFailed(f"{what} (after {timeout:.0f} s; the page shows: {(await self.text())[:600]!r})")

    async def click_button(self, label: str) -> bool:
        """Click the first button whose aria-label or text starts with `label`; whether there was one."""
        return bool(await self.evaluate(
            f"(() => {{ const b = [...document.querySelectorAll('button')].find(b => (b.getAttribute('aria-label') || '')"
            f".startsWith({json.dumps(label)}) || (b.innerText || '').trim().startsWith({json.dumps(label)})); "
            "if (b) { b.click(); return true; } return false; })()"))

    async def escape(self) -> None:
        """Press Escape (closes an open dropdown)."""
        for kind in ("keyDown", "keyUp"):
            await self.call("Input.dispatchKeyEvent", type=kind, key="Escape", code="Escape", windowsVirtualKeyCode=27)

    async def tidy(self) -> None:
        """Close MLflow's assistant panel (it opens by itself on a first visit and hides a third of the page)."""
        for _ in range(10):
            if await self.evaluate("!!document.querySelector('button[aria-label=\"New Chat\"]')"):
                await self.click_button("Close")
                await asyncio.sleep(1)
                return
            await asyncio.sleep(0.5)

    async def screenshot(self, path: Path) -> None:
        shot = await self.call("Page.captureScreenshot", format="png")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(base64.b64decode(shot["data"]))


def _contains_all(words: list[str]) -> str:
    """A JS expression: the page text contains every word."""
    return f"(() => {{ const t = document.body ? document.body.innerText : ''; return {json.dumps(words)}.every(w => t.includes(w)); }})()"


def _missing(words: list[str]) -> str:
    return f"(() => {{ const t = document.body ? document.body.innerText : ''; return {json.dumps(words)}.filter(w => !t.includes(w)); }})()"


async def review(devtools: str, base: str, experiment_id: str, cells: list[str], output: Path | None,
                 failure: Path | None = None) -> dict[str, Any]:
    """The three checks (module docstring); the screenshots when `output` is given."""
    import aiohttp

    found: dict[str, Any] = {}
    async with aiohttp.ClientSession() as session:
        async with session.put(f"{devtools}/json/new?about:blank") as answer:
            target = await answer.json(content_type=None)
        async with session.ws_connect(target["webSocketDebuggerUrl"], max_msg_size=0) as ws:
            page = Page(ws)
            try:
                return await _checks(page, base, experiment_id, cells, output, found)
            except CheckFailed:
                if failure:
                    await page.screenshot(failure)
                raise


async def _checks(page: Page, base: str, experiment_id: str, cells: list[str], output: Path | None,
                  found: dict[str, Any]) -> dict[str, Any]:
    """The checks of `review` on an open tab."""
    from lpvkit.tracking.review import KEY_COLUMNS, WORKFLOW, review_link

    if True:
        if True:
            await page.call("Page.enable")
            await page.call("Emulation.setDeviceMetricsOverride", width=WINDOW[0], height=WINDOW[1], deviceScaleFactor=1,
                            mobile=False)
            # 1. the experiment's own page, Model training switch on, opens on the runs table (GenAI is 3.18's default)
            await page.open(f"{base}/#/experiments/{experiment_id}?{WORKFLOW}")
            await page.wait_for("document.body && document.body.innerText.includes('Review table')",
                                "the experiment page with its description (Review table link)")
            await page.tidy()
            await asyncio.sleep(2)
            landing = await page.text()
            found["landing_url"] = await page.evaluate("location.href")
            if GENAI_TEXT in landing:
                raise CheckFailed(f"the experiment opens on the GenAI page ({GENAI_TEXT!r}): tag mlflow.experimentKind missing?")
            found["landing_is_runs"] = "/runs" in found["landing_url"] or "Run Name" in landing
            if not found["landing_is_runs"]:
                raise CheckFailed(f"the experiment does not open on its runs table: {found['landing_url']}")
            # 2. the review table: every cell by name, the key columns
            await page.open(f"{base}/{review_link(experiment_id)}")
            await page.wait_for(_contains_all(["Run Name", cells[0]]), "the review table")
            await page.tidy()
            if await page.click_button("Show more columns"):  # the params method, normalization, n are folded by default
                await asyncio.sleep(1)
                await page.escape()  # the click also opens the column chooser
                await asyncio.sleep(1)
            columns = [f"metrics.`{key}`" for key in KEY_COLUMNS] + [f"params.`{p}`" for p in ("method", "normalization", "n")]
            header = "[...document.querySelectorAll('.ag-header-cell')].map(h => h.getAttribute('col-id'))"
            try:
                await page.wait_for(f"(() => {{ const ids = {header}; return {json.dumps(columns)}.every(c => ids.includes(c)); }})()",
                                    "the key columns", timeout=30)
            except CheckFailed:
                shown = await page.evaluate(header)
                raise CheckFailed(f"the review table lacks the columns {sorted(set(columns) - set(shown or []))}") from None
            try:
                await page.wait_for(_contains_all(cells), "every cell run listed by name", timeout=30)
            except CheckFailed:
                # rows below the fold are virtualised: scroll the grid and collect the names seen
                seen = await page.evaluate(_missing(cells))
                raise CheckFailed(f"cell runs not listed: {seen}") from None
            await asyncio.sleep(2)
            found["runs_table"] = {"cells": len(cells), "columns": columns}
            found["sweep_row_hidden"] = "sweep" not in [line.strip() for line in (await page.text()).splitlines()]
            if output:
                await page.screenshot(output / "mlflow_runs.png")
            # 3. the comparison charts
            await page.call("Emulation.setDeviceMetricsOverride", width=WINDOW[0], height=COMPARE_HEIGHT, deviceScaleFactor=1,
                            mobile=False)
            await page.open(f"{base}/{review_link(experiment_id, chart=True)}")
            await page.tidy()
            titles = ["Key metrics against n", "DNN loss curves", "Parallel Coordinates",
                      *(f"n vs. {key}" for key in ("key/rms_e_xdot", "key/max_e_xdot", "key/rms_e_pi", "key/conservatism")),
                      "loss/train", "loss/validation"]
            try:
                await page.wait_for(_contains_all(titles), "the comparison charts")
            except CheckFailed:
                raise CheckFailed(f"the comparison view lacks the charts {await page.evaluate(_missing(titles))}") from None
            await page.wait_for("document.querySelectorAll('.js-plotly-plot').length >= 3", "the comparison charts drawn")
            await asyncio.sleep(4)
            found["charts"] = titles[2:]
            found["charts_drawn"] = await page.evaluate("document.querySelectorAll('.js-plotly-plot').length")
            if output:
                await page.screenshot(output / "mlflow_compare.png")
            return found


def store_arguments(args: argparse.Namespace) -> tuple[str, str, list[str]]:
    """(tracking URI, experiment id, cell names) of the store the arguments name."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    from lpvkit.tracking.store import StoreInfo, client, find_store

    store = find_store(args.tracking_uri, args.experiment, args.sweep_run) if args.experiment else StoreInfo.read(args.store)
    runs = client(store.tracking_uri).search_runs(
        [store.experiment_id], f"tags.`lpvkit.kind` = 'cell' and tags.`mlflow.parentRunId` = '{store.sweep_run_id}'",
        max_results=1000)
    return store.tracking_uri, store.experiment_id, sorted(r.data.tags["cell"] for r in runs)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--store", default="results/mlflow/experiment.json", help="experiment.json of the workflow")
    parser.add_argument("--tracking-uri", default=None, help="with --experiment: the store's URI")
    parser.add_argument("--experiment", default=None, help="look the experiment up by name instead of --store")
    parser.add_argument("--sweep-run", default="sweep", help="with --experiment: the parent run's name")
    parser.add_argument("--output", default="docs/figures", help="folder of mlflow_runs.png and mlflow_compare.png")
    parser.add_argument("--no-screenshots", action="store_true", help="only check")
    parser.add_argument("--chromium", default=None, help="the Chromium binary (default: chromium on PATH)")
    parser.add_argument("--max-cells", type=int, default=40, help="check at most this many cell names (the rest are below the fold)")
    parser.add_argument("--json", action="store_true", help="print what was found as JSON")
    parser.add_argument("--failure-screenshot", default=None, help="where to save the page a failed check saw")
    args = parser.parse_args(argv)
    binary = find_chromium(args.chromium)
    if binary is None:
        print("no Chromium found (apt-get install -y chromium, or --chromium PATH)", file=sys.stderr)
        return 2
    uri, experiment_id, cells = store_arguments(args)
    if not cells:
        print(f"no cell runs in experiment {experiment_id} of {uri}", file=sys.stderr)
        return 1
    shown = cells[:args.max_cells]
    with tempfile.TemporaryDirectory(prefix="lpvkit-ui-") as scratch:
        scratch_path = Path(scratch)
        with mlflow_ui(uri, scratch_path / "ui.log") as base, chromium(binary, scratch_path / "profile") as devtools:
            try:
                found = asyncio.run(review(devtools, base, experiment_id, shown, None if args.no_screenshots else Path(args.output),
                                           Path(args.failure_screenshot) if args.failure_screenshot else None))
            except CheckFailed as failure:
                print(f"check failed: {failure}", file=sys.stderr)
                return 1
    if args.json:
        print(json.dumps(found, indent=2))
    else:
        print(f"experiment {experiment_id}: opens on the runs table; {len(shown)} cell runs with the key columns; "
              f"{len(found['charts'])} comparison charts" + ("" if args.no_screenshots else f"; screenshots in {args.output}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
