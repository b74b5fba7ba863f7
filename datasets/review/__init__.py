"""`rig label serve`: review a session's labels in a browser page on 127.0.0.1.

`api` answers the page's requests as plain functions over the session folder, `server`
carries them over HTTP with a token, and `static/` is the page itself, shipped with the
package (no network at run time).
"""
