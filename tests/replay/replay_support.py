"""Helpers of the replay tests: the hostile name, the system browser, a page opened from file://."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

HOSTILE_NAME = "</script><script>alert(1)"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def chromium_path() -> str | None:
    candidate = os.environ.get("SAFEWING_CHROMIUM") or "/usr/bin/chromium"
    return candidate if Path(candidate).is_file() else shutil.which("chromium")


def trajectory(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "trajectory.npz", allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


class Page:
    """One page opened from ``file://`` with every request, console message and dialog logged."""

    def __init__(self, browser, path: Path, viewport=(1400, 900)):
        self.url = Path(path).resolve().as_uri()
        self.page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
        self.console: list[tuple[str, str]] = []
        self.requests: list[str] = []
        self.dialogs: list[str] = []
        self.page.on("console", lambda message: self.console.append((message.type, message.text)))
        self.page.on("pageerror", lambda error: self.console.append(("pageerror", str(error))))
        self.page.on("dialog", self._dialog)
        self.page.route("**/*", self._route)
        self.page.goto(self.url)
        self.page.wait_for_function("window.safewingReplay && (safewingReplay.ready || safewingReplay.error)")

    def _dialog(self, dialog) -> None:
        self.dialogs.append(dialog.message)
        dialog.dismiss()

    def _route(self, route) -> None:
        self.requests.append(route.request.url)
        if route.request.url == self.url:
            route.continue_()
        else:
            route.abort()

    def eval(self, script: str, arg=None):
        return self.page.evaluate(script, arg)

    @property
    def errors(self) -> list[tuple[str, str]]:
        return [entry for entry in self.console if entry[0] in ("error", "pageerror")]

    def foreign_requests(self) -> list[str]:
        return [url for url in self.requests if url != self.url]
