"""Commercial CANopen devices played by the simulator: a CiA 402 servo drive and a CiA 401 analog I/O module.

Each device's object dictionary is loaded from its EDS by ``canopen.objectdictionary.import_od`` and
served by a ``canopen.LocalNode`` (its SDO server, data store and read/write callbacks, its EMCY
producer); the CiA 301 services the library runs on threads (heartbeat producer, periodic PDOs, the
Notifier) are replaced by schedules on the simulator's clock (:mod:`firmware_sim.canopen.node`), so a
device never blocks, never starts a thread and produces the same frames for the same seed.

    cia402.Cia402DcDrive      bench entry ``class = "motor"``, ``driver = "cia402"``: over the DC motor physics
    cia401.Cia401Module       one node, several bench entries (one per channel, ``driver = "cia401"``)
    router.CanopenRouter      the simulator's COB-ID routing to these nodes
    factory                   which firmware class plays an entry with ``driver = "cia402"`` / ``"cia401"``
    testing.MasterRig         an independent canopen-library master against an embedded simulator (tests)
"""
