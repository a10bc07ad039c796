"""Real-time interactive viewer in the browser (``mimic serve``, ``mimic demo``).

:mod:`.messages` is the wire protocol (and the per-client outbox),
:mod:`.views` turns timeline chunks into frame payloads per format,
:mod:`.server` is the starlette app (transport only), :mod:`.testing` runs
it in a background thread, ``static/`` is the page.  The synthesis per
session lives in :mod:`mimic.stream`, the input symbolisers in
:mod:`mimic.inputs.live`.
"""
