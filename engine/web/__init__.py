"""The floor plan in a browser: a page on any touch screen streams Pointer Events to the engine.

>>> from penwalk.web import messages
>>> messages.PROTOCOL_VERSION
1

| module | owns |
|---|---|
| ``messages`` | the page's messages: schema, limits, validation (``MessageError``) |
| ``clock`` | mapping the page's clock onto the engine's monotonic clock |
| ``server`` | the aiohttp server (page, floor plan, WebSocket) on the engine's own loop |
| ``guard`` | the server's connections: accepted, capped below the descriptor limit, timed out |
| ``page/`` | the static page bundle (HTML, JS, CSS; no build step), docs/web.md "The page" |

The source that turns the messages into samples is ``penwalk.sources.web``; the log of a
take's messages is ``penwalk.formats.pointerlog``; the formats are in docs/web.md.
"""
