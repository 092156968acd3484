"""The vendor sources' conversions (NDI replies, QTM 6DOF packets) against independent references, the
NatNet packets the simulator sends against the natnet library's parsers, and bench-file errors with file:line."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from trackerrun import OPTITRACK

from firmware_sim import natnet_packets as P
from host.trackers.ndi import frame_from_ndi
from host.trackers.qtm import frame_from_6d
from protocol.bench_file import load_bench
from protocol.tomlfile import FileError


def test_ndi_reply_to_frame_in_metres_and_xyzw():
    rot = Rotation.from_euler("z", 40, degrees=True)
    qx, qy, qz, qw = rot.as_quat()                                  # scipy: scalar last
    reply = ([10, 11], [0.0, 0.0], [1234, 1234],
             [np.array([qw, qx, qy, qz, 12.5, -3.0, 240.0]), np.full(7, np.nan)], [0.1, np.nan])
    fr = frame_from_ndi(reply, 5.0)
    assert fr.t == fr.arrival_t == 5.0 and fr.number == 1234
    assert np.allclose(fr.bodies[1].position, [0.0125, -0.003, 0.240])
    assert np.allclose(fr.bodies[1].quaternion, (qx, qy, qz, qw)) and fr.bodies[1].valid
    assert not fr.bodies[2].valid and np.all(np.isnan(fr.bodies[2].position))


def test_qtm_6d_to_frame_matrix_column_major():
    rot = Rotation.from_euler("xyz", [10, -20, 35], degrees=True)
    matrix = tuple(rot.as_matrix().flatten(order="F"))              # QTM sends the matrix column by column
    bodies = [((100.0, 200.0, -50.0), (matrix,)), ((math.nan, math.nan, math.nan), (tuple([math.nan] * 9),))]
    fr = frame_from_6d(bodies, 77, 2_500_000, 1.25)
    assert fr.number == 77 and fr.tracker_t == pytest.approx(2.5)
    assert np.allclose(fr.bodies[1].position, [0.1, 0.2, -0.05])
    q = np.array(fr.bodies[1].quaternion)
    assert abs(abs(np.dot(q, rot.as_quat())) - 1.0) < 1e-9          # same rotation (q and -q alike)
    assert not fr.bodies[2].valid


def test_simulated_motive_packets_parse_with_the_natnet_library():
    from natnet.data_descriptions import DataDescriptions
    from natnet.data_frame import DataFrame
    from natnet.packet_buffer import PacketBuffer
    from natnet.server_info import ServerInfo
    from natnet.version import Version

    def buffer(data):
        mid, _payload = P.split(data)
        buf = PacketBuffer(data)
        buf.pointer = 4
        return mid, buf

    mid, buf = buffer(P.server_info(10_000_000, 1511))
    info = ServerInfo.read_from_buffer(buf, None)
    assert mid == P.NAT_SERVERINFO and info.nat_net_protocol_version == Version(4, 1, 0, 0)
    v = info.nat_net_protocol_version
    mid, buf = buffer(P.model_definitions([P.BodyDescription("tip", 1, ((0.0, 0.0, 0.0),)),
                                           P.BodyDescription("base", 2, ((0.03, 0, 0), (0, 0.03, 0), (0, 0, 0.01)))]))
    desc = DataDescriptions.read_from_buffer(buf, v)
    assert [(d.name, d.id_num, len(d.markers)) for d in desc.rigid_bodies] == [("tip", 1, 1), ("base", 2, 3)]
    assert desc.rigid_bodies[1].markers[2].pos == pytest.approx((0.0, 0.0, 0.01))
    q = (0.0, 0.0, math.sin(math.radians(15)), math.cos(math.radians(15)))
    data = P.frame_of_data(42, [P.BodyPose(1, (0.1, -0.2, 0.3), q, True), P.BodyPose(2, (0.05, -0.02, 0.01), q, False)],
                           [P.LabeledMarker(2, 1, (1.0, 2.0, 3.0))], 0.42, (4_200_000, 4_220_000, 4_240_000))
    mid, buf = buffer(data)
    df = DataFrame.read_from_buffer(buf, v)
    assert mid == P.NAT_FRAMEOFDATA and df.prefix.frame_number == 42 and buf.pointer == len(data)
    assert [(rb.id_num, rb.tracking_valid) for rb in df.rigid_bodies] == [(1, True), (2, False)]
    assert df.rigid_bodies[0].pos == pytest.approx((0.1, -0.2, 0.3)) and df.rigid_bodies[0].rot == pytest.approx(q)
    lm = df.labeled_markers[0]
    assert (lm.model_id, lm.marker_id, lm.occluded) == (2, 1, False) and lm.pos == pytest.approx((1.0, 2.0, 3.0))
    assert df.suffix.timestamp == pytest.approx(0.42)
    assert (df.suffix.stamp_transmit - df.suffix.stamp_camera_mid_exposure) / 10_000_000 == pytest.approx(0.004)
    with pytest.raises(ValueError, match="header says"):
        P.split(data[:-1])


@pytest.mark.parametrize("old, new, where, message", [
    ('driver = "natnet"', 'driver = "cia402"', "driver", "driver 'cia402' is not one for class tracker"),
    ('server = "127.0.0.1"', 'server = "motive-pc"', "server", "not an IPv4 address"),
    ('on_lost = "abort"', 'on_lost = "ignore"', "on_lost", "on_lost"),
    ("base_body = 2 ", "base_body = 1 ", "base_body", "is the tip body too"),
    ("base_markers_m = [[0.03, 0.0, 0.0], [0.0, 0.03, 0.0], [-0.03, 0.0, 0.0], [0.0, -0.02, 0.01]]",
     "base_markers_m = [[0.01, 0.0, 0.0], [0.02, 0.0, 0.0], [0.03, 0.0, 0.0]]", "base_markers_m", "collinear"),
])
def test_bad_tracker_entries_are_refused_with_file_and_line(tmp_path, old, new, where, message):
    from protocol.tracker_config import parse_tracker_config

    text = OPTITRACK.read_text()
    assert old in text
    path = tmp_path / "bench.toml"
    path.write_text(text.replace(old, new, 1))
    line = next(i + 1 for i, t in enumerate(path.read_text().splitlines()) if t.startswith(where))
    with pytest.raises(FileError) as err:
        bench = load_bench(path)
        parse_tracker_config(bench, bench.device("tracker"))
    assert message in str(err.value) and f"bench.toml:{line}" in str(err.value)


def test_a_host_side_tracker_is_not_on_the_bus_budget():
    bench = load_bench(OPTITRACK)
    assert not bench.device("tracker").on_bus
    assert not [s for s in bench.budget().streams if s.name.startswith("tracker.")]


@pytest.mark.parametrize("fields, message", [
    ('using = "tip_poses"\nroles = ["tendon:1"]\npose_setpoints_m = [0.0, 0.001]',
     "2 values are not 3 or more poses of 1 setpoints"),
    ('using = "tip_poses"\nroles = ["tendon:1"]\npose_setpoints_m = [0.0, 0.001, 0.5]', "outside [-0.005, 0.02] m"),
    ('using = "tip_poses"', "needs roles and pose_setpoints_m"),
    ('using = "poses"', "is not one of base_markers, tip_poses"),
])
def test_bad_register_tracker_steps_are_refused_with_file_and_line(tmp_path, fields, message):
    from host.sequence import load_sequence

    seq = tmp_path / "seq.toml"
    seq.write_text(f'[sequence]\nname = "s"\nbench = "{OPTITRACK}"\n\n[[steps]]\ntype = "register_tracker"\n{fields}\n')
    with pytest.raises(FileError) as err:
        load_sequence(seq)
    assert message in str(err.value) and "seq.toml:" in str(err.value)


def test_register_tracker_needs_a_host_side_tracker(tmp_path):
    from host.sequence import load_sequence

    seq = tmp_path / "seq.toml"
    native = OPTITRACK.parent / "isbister-endoscope.toml"
    seq.write_text(f'[sequence]\nname = "s"\nbench = "{native}"\n\n[[steps]]\ntype = "register_tracker"\n')
    with pytest.raises(FileError, match="needs a host-side tracker"):
        load_sequence(seq)


def test_an_ndi_tracker_in_an_embedded_run_names_why_it_has_no_frames(tmp_path):
    from host.trackers.ndi import NdiSource
    from protocol.clock import SimClock
    from protocol.tracker_config import HostTrackerConfig

    cfg = HostTrackerConfig("ndi", 0.025, "127.0.0.1", 1510, 1511, "127.0.0.1", 1, 2, None, "abort", 2.0, 3.0,
                            str(tmp_path / "none"), (), None)
    source = NdiSource(cfg, SimClock())
    source.open(0.0)
    assert source.poll(1.0) == [] and "embedded run" in source.error and source._thread is None


def test_an_embedded_run_with_an_ndi_tracker_aborts_at_arming_and_says_why(tmp_path):
    from trackerrun import run_embedded, write_sequence

    text = OPTITRACK.read_text()
    start, end = text.index('[[devices]]\nname = "tracker"'), text.index("[plant]")
    entry = (f'[[devices]]\nname = "tracker"\nclass = "tracker"\nnode = 0\nrole = "tracker"\ndriver = "ndi"\n'
             f'[devices.tracker]\nserial_port = "{tmp_path / "aurora"}"\n\n')
    bench = tmp_path / "bench.toml"
    bench.write_text((text[:start] + entry + text[end:]).replace('solver = "model"', 'solver = "standin"', 1))
    seq = write_sequence(tmp_path, bench, '[[steps]]\ntype = "hold"\nduration_s = 0.1\n')
    result, _, _, events = run_embedded(seq, tmp_path / "run")
    assert not result.ok and "no heartbeat from tracker" in result.reason
    errors = [e for e in events if e["type"] == "tracker_error"]
    assert errors and "embedded run" in errors[0]["error"] and not (tmp_path / "aurora").exists()


def test_a_simulated_tracker_built_only_for_its_plant_takes_no_address():
    """The live view builds the bench's firmware for its plant (never ticked): it must neither take the bench's
    NatNet address from the simulator nor make a real-time host on a real bench look for one in-process."""
    from firmware_sim.registry import make_firmware
    from protocol.codec import get_codec
    from protocol.loopback_net import existing_network
    from protocol.spec import load_spec

    bench = load_bench(OPTITRACK)
    spec, codec = load_spec(), get_codec()
    first = make_firmware(bench, bench.device("tracker"), spec, codec, 0)
    second = make_firmware(bench, bench.device("tracker"), spec, codec, 0)     # no "address already bound"
    assert existing_network(bench) is None and first.server.transport is None
    second.tick(0.0, 0.001)                                                    # a simulated one takes it then
    assert ("127.0.0.1", 1510) in existing_network(bench).bound
