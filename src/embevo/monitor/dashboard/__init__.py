"""The web dashboard: a run or a sweep in the browser, live while it runs.

`views` reads the records into JSON-ready answers, `app` serves them and the page's own
static files (read-only, nothing else), `serving` runs the app on a socket of its own.
"""

HOST = "127.0.0.1"
"""Where the dashboard listens unless told otherwise: loopback only."""
PORT = 8765
