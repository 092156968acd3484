"""The bench in the browser: a local web page (``vsbench view``, ``vsbench run SEQ --view``).

    box = SnapshotBox()                       # the latest state, written by the host, read by the server
    publisher = RunPublisher(box, sim=sim)    # runner.view = publisher: one snapshot per cycle (throttled)
    server = ViewServer(box, stop=...)        # aiohttp in its own thread and asyncio loop
    url = server.start()                      # http://127.0.0.1:PORT/?token=TOKEN

Modules: ``snapshot`` (the plain-data state and its thread-safe box), ``publish`` (snapshots of a running
sequence, paced or not; the model-shape worker thread), ``shape`` (the robot's backbone from the model),
``sources`` (a running sequence as the server's source), ``watch`` (a passive listener on a live bus, with the
operator stop), ``replay`` (a run directory at any time), ``layout`` (plot groups and device list of a bench),
``server`` (HTTP, websocket, token), ``attach`` (``vsbench run --view``), ``static/`` (the page: plain
JavaScript on 2D canvases, nothing from the internet).
"""
