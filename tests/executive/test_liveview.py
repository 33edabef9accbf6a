"""Live view: the page and the status endpoint on 127.0.0.1 while a run ticks."""

from __future__ import annotations

import json
import threading
import urllib.request
from collections.abc import Callable
from pathlib import Path

from executive.liveview import LiveView
from executive.loader import load_tree
from executive.runner import Runner, RunOptions


def _get(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=10) as response:
        return bytes(response.read())


def test_live_view_serves_the_page_and_the_statuses_of_a_running_tree(
    write: Callable[[str, str], Path],
) -> None:
    tree = load_tree(
        write("t.yaml", "root:\n  sequence:\n    children: [success, {wait: {duration_s: 60}}]\n")
    )
    runner = Runner(tree, options=RunOptions(realtime=True, max_time_s=60))
    ticked = threading.Event()
    runner.on_tick = lambda r: ticked.set()
    view = LiveView(runner, port=0)
    thread = threading.Thread(target=runner.run)
    thread.start()
    try:
        assert view.url.startswith("http://127.0.0.1:")
        assert b"ambidex live view" in _get(view.url)
        assert ticked.wait(timeout=30)
        status = json.loads(_get(view.url + "status.json"))
        assert [n["name"] for n in status["nodes"]] == ["sequence", "success", "wait"]
        assert status["statuses"] == ["RUNNING", "SUCCESS", "RUNNING"]
        assert status["tick"] >= 0 and status["done"] is False
    finally:
        runner.request_stop()
        thread.join(timeout=30)
        view.close()
    assert not thread.is_alive()
