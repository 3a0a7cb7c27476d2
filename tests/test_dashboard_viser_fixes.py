"""viser 1.1.1 wakes its send loops from the caller's thread, racing its own event loop
("deque mutated during iteration" in a 30-minute soak). ism_lab.dashboard.viser_fixes
moves every touch of the waiters onto viser's loop; updates still reach the browser."""

import collections
import threading
import time

import viser
import websockets.sync.client

from ism_lab.dashboard.viser_fixes import install
from ism_lab.bench.headless_browser import free_port, wait_for


class _RecordingDeque(collections.deque):
    """The waiters of an asyncio.Event, noting which thread walks them."""

    def __init__(self, *args, threads: list):
        super().__init__(*args)
        self.threads = threads

    def __iter__(self):
        self.threads.append(threading.get_ident())
        return super().__iter__()


def test_gui_updates_from_another_thread_touch_viser_waiters_only_on_its_event_loop():
    install()
    port = free_port()
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    try:
        buffer = server._websock_server._broadcast_buffer
        loop = buffer.event_loop
        loop_thread = []
        loop.call_soon_threadsafe(lambda: loop_thread.append(threading.get_ident()))
        wait_for(lambda: loop_thread, 5)
        walked: list = []
        buffer.message_event._waiters = _RecordingDeque(buffer.message_event._waiters, threads=walked)
        text = server.gui.add_text("count", "0")
        with websockets.sync.client.connect(
            f"ws://127.0.0.1:{port}", max_size=None, subprotocols=[f"viser-v{viser.__version__}"]
        ) as ws:
            received = 0
            for i in range(60):  # this thread is the dashboard's loop: it writes, viser sends
                text.value = str(i)
                time.sleep(0.03)  # 30 Hz, as the scene: viser's send loop sleeps between updates
                try:
                    while ws.recv(timeout=0):
                        received += 1
                except TimeoutError:
                    pass
            deadline = time.monotonic() + 5
            while received < 3 and time.monotonic() < deadline:
                ws.recv(timeout=5)
                received += 1
        assert walked, "viser never woke its send loops"
        assert set(walked) == {loop_thread[0]}, "the waiters were walked outside viser's event loop"
        assert received >= 3, "updates stopped reaching the client"
    finally:
        server.stop()


def test_buttons_carry_their_icons_read_from_the_zip_opened_once():
    """The icons come from one open zip now (viser opened it per icon, 0.7 s of a
    dashboard's start): a button shows the icon it was given, and the one it is changed to."""
    import zipfile

    from viser import _icons

    install()
    with zipfile.ZipFile(_icons.ICONS_DIR / "tabler-icons.zip") as icons:
        svg = {name: icons.read(f"{name}.svg").decode() for name in ("player-play", "player-pause")}
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        button = server.gui.add_button("Pause training", icon=viser.Icon.PLAYER_PLAY)
        assert button._impl.props._icon_html == svg["player-play"] and svg["player-play"].startswith("<svg")
        button.icon = viser.Icon.PLAYER_PAUSE
        assert button._impl.props._icon_html == svg["player-pause"]
    finally:
        server.stop()
