"""The browsers the dashboard serves: a notification in one (or all), and a file for
them to save. One home for the download loop the export, the arena's export and the
video share; a browser that left meanwhile is skipped."""

from __future__ import annotations

import contextlib

import viser


class Browsers:
    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self.notices: list[tuple[str, bool]] = []  # the latest notifications, for tests and describe()

    def _targets(self, client) -> list:
        """`client` (a handle or its id), or every browser when it is None."""
        clients = self.server.get_clients()
        if client is None:
            return list(clients.values())
        cid = client if isinstance(client, int) else client.client_id
        return [clients[cid]] if cid in clients else []

    def notify(self, client, text: str, error: bool = False, title: str | None = None) -> None:
        """Only the loop thread calls this (it keeps `notices`)."""
        self.notices = (self.notices + [(text, error)])[-50:]
        for c in self._targets(client):
            with contextlib.suppress(Exception):  # a browser that just closed
                c.add_notification(
                    title or ("Not possible" if error else "ISM Lab"),
                    text,
                    auto_close_seconds=6.0,
                    color="red" if error else "blue",
                )

    def download(self, client, name: str, data: bytes) -> None:
        """Send a file to save (from any thread: it changes nothing of the dashboard's)."""
        for c in self._targets(client):
            with contextlib.suppress(Exception):  # the browser left meanwhile
                c.send_file_download(name, data, save_immediately=True)
