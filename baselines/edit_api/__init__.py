"""Video-editing API adapter (``edit-api``): job protocol client, provider profiles, cache, mock server.

Modules: ``http`` (bounded, redirect-safe requests with retries), ``profiles`` (API -> protocol
mappings), ``client`` (submit -> poll -> fetch), ``media`` (encode inputs, check the returned
video), ``cache`` (content-hash cache of finished jobs), ``adapter`` (the models), ``mock`` (a
loopback server speaking the protocol, for tests and trying the adapter).
"""
