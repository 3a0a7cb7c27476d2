"""Behaviour viser's page lacks, added as small scripts to the page it serves (a copy of
viser's index.html, made once per process; viser's own files are left alone).

- LEAVE_COMMITS: a committed field (committed_fields.py) is submitted when the user
  leaves it after changing it, as Enter submits it.
- SUBMITS_AFTER_VALUES: a form's submit waits until the field's last value has been
  sent, which viser's page can otherwise drop.
- ROW_PICKS: a click on a row of the Runs tab's table picks that policy in *Policy*, as
  choosing it there does (the table is HTML, which sends nothing to the server itself).
- TIMELINE_IN_VIEW: the replay's timeline is scrolled into view when *Replay* opens it.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

# Submit the form around a field when the focus leaves it after a change (typing, the
# arrow keys, the field's step buttons). Enter submits natively (viser's form has a
# hidden submit button); its submit marks the form clean, so leaving it after Enter
# sends nothing more.
LEAVE_COMMITS = """<script>
(() => {
  const changed = new WeakSet();
  const formOf = (node) => (node instanceof Element ? node.closest("form") : null);
  const mark = (e) => { const form = formOf(e.target); if (form) changed.add(form); };
  document.addEventListener("input", mark, true);
  document.addEventListener("keydown", (e) => { if (e.key === "ArrowUp" || e.key === "ArrowDown") mark(e); }, true);
  document.addEventListener("pointerdown", (e) => { if (!(e.target instanceof HTMLInputElement)) mark(e); }, true);
  document.addEventListener("submit", (e) => changed.delete(e.target), true);
  document.addEventListener("focusout", (e) => {
    const form = formOf(e.target);
    if (!form || !changed.has(form) || form.contains(e.relatedTarget)) return;
    changed.delete(form);
    form.requestSubmit();
  }, true);
})();
</script>"""

# viser's page sends every control's messages through one 50 ms throttle that keeps only
# the latest message (ControlPanel/Generated.tsx, WebsocketUtils.ts): a form's submit
# within 50 ms of the last keystroke took the place of that keystroke's value, so the
# server committed what the field held before ("3" for "33" typed fast, then Enter).
# Each submit is held back past the throttle's window, so the value goes first and the
# submit after it; a submit made while one is held is the same commit.
SUBMITS_AFTER_VALUES = """<script>
(() => {
  const THROTTLE_MS = 50, HOLD_MS = 3 * THROTTLE_MS;
  const held = new WeakSet(), released = new WeakSet();
  window.addEventListener("submit", (e) => {
    const form = e.target;
    if (released.has(form)) { released.delete(form); return; }
    e.preventDefault();
    e.stopImmediatePropagation();
    if (held.has(form)) return;
    held.add(form);
    setTimeout(() => { held.delete(form); released.add(form); form.requestSubmit(); }, HOLD_MS);
  }, true);
})();
</script>"""

# A click on a row of the Runs table (rows carry the Policy dropdown's label for their
# policy in data-policy) opens *Policy* and clicks that option, as a user would.
ROW_PICKS = """<script>
(() => {
  document.addEventListener("click", (e) => {
    const row = e.target instanceof Element ? e.target.closest("tr[data-policy]") : null;
    if (!row) return;
    const label = [...document.querySelectorAll("label")].find((l) => l.textContent.trim() === "Policy");
    const input = label && label.htmlFor ? document.getElementById(label.htmlFor) : null;
    if (!input) return;
    input.click();
    const pick = (tries) => {
      const option = [...document.querySelectorAll("[role=option]")]
        .find((o) => o.textContent.trim() === row.dataset.policy);
      if (option) option.click();
      else if (tries > 0) setTimeout(() => pick(tries - 1), 50);
    };
    pick(40);
  });
})();
</script>"""

# The replay's timeline sits over the tabs, out of view of the Runs tab's Replay button
# that opens it: after that button, scroll the timeline into view once it is shown.
TIMELINE_IN_VIEW = """<script>
(() => {
  document.addEventListener("click", (e) => {
    const button = e.target instanceof Element ? e.target.closest("button") : null;
    if (!button || button.textContent.trim() !== "Replay") return;
    const show = (tries) => {
      const label = [...document.querySelectorAll("label")].find((l) => l.textContent.trim() === "Decision");
      if (label && label.offsetParent !== null) label.scrollIntoView({block: "center"});
      else if (tries > 0) setTimeout(() => show(tries - 1), 100);
    };
    show(50);
  });
})();
</script>"""

SCRIPTS = (LEAVE_COMMITS, SUBMITS_AFTER_VALUES, ROW_PICKS, TIMELINE_IN_VIEW)
_installed = False


def install() -> None:
    """Serve viser's page with SCRIPTS in it, for every ViserServer made after this
    (idempotent)."""
    global _installed
    if _installed:
        return
    from viser import infra

    original_init: Callable[..., None] = infra.WebsockServer.__init__
    page = Path(infra.__file__).resolve().parent.parent / "client" / "build" / "index.html"
    try:
        html = page.read_text(encoding="utf-8")
    except OSError:
        html = ""
    if "</body>" not in html:
        warnings.warn(
            "viser's page changed: number fields commit on Enter only, and table rows pick nothing", stacklevel=2
        )
        return
    folder = Path(tempfile.mkdtemp(prefix="ism-lab-viser-page-"))
    (folder / "index.html").write_text(html.replace("</body>", "".join(SCRIPTS) + "</body>", 1), encoding="utf-8")
    atexit.register(shutil.rmtree, folder, True)

    def __init__(self, *args, http_server_root=None, **kwargs) -> None:
        if http_server_root is not None and Path(http_server_root).resolve() == page.parent:
            http_server_root = folder
        original_init(self, *args, http_server_root=http_server_root, **kwargs)

    infra.WebsockServer.__init__ = __init__  # type: ignore[method-assign]  # a patch of viser's class, on purpose
    _installed = True
