"""The bag writer core and message definitions, checked with two independent readers.

No ROS here: messages are serialized with rosbags' own CDR serializer, the bag is written with
core.bag.BagWriter and read back with rosbags (metadata.yaml + MCAP) and the mcap / mcap_ros2
readers, which must agree with each other and with what was written. (That the cores and the
analysis import no ROS: test_package_nabi_bringup.py.)
"""
import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from nabi_bringup.core.bag import BagError, BagWriter, qos_profile_dict
from nabi_bringup.core.msgdefs import MessageDefinitionError, MessageDefinitions, field_types


@pytest.fixture(scope="module")
def definitions():
    return MessageDefinitions()


def test_schema_holds_every_nested_type_once(definitions):
    text = definitions.schema_text("nav_msgs/msg/Odometry")
    names = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    assert sorted(names) == sorted(set(names))
    assert {"std_msgs/msg/Header", "builtin_interfaces/msg/Time", "geometry_msgs/msg/Vector3",
            "geometry_msgs/msg/TwistWithCovariance"} <= set(names)
    assert definitions.type_hash("nav_msgs/msg/Odometry").startswith("RIHS01_")


@pytest.mark.parametrize("type_name", ["nav_msgs/msg/Odometry", "diagnostic_msgs/msg/DiagnosticArray",
                                       "nabi_msgs/msg/GaitState", "rcl_interfaces/msg/ParameterEvent"])
def test_type_description_and_msg_parsing_agree_on_dependencies(definitions, type_name):
    """Two ways of listing the nested types: rosidl's type description and our .msg parser."""
    parsed = MessageDefinitions(definitions.prefixes)
    original = parsed._file
    parsed._file = lambda name, suffix: None if suffix == ".json" else original(name, suffix)
    assert parsed.dependencies(type_name) == definitions.dependencies(type_name)


def test_field_types_skip_constants_primitives_and_bounds():
    text = "uint8 A=1\nstring<=8 s\nfloat64[3] v\nPoint[] points  # comment\nHeader header\nfoo/Bar[<=2] b\n"
    assert field_types(text, "geometry_msgs") == ["geometry_msgs/msg/Point", "std_msgs/msg/Header", "foo/msg/Bar"]


def test_unknown_type_is_a_clear_error(definitions):
    with pytest.raises(MessageDefinitionError, match="no .msg file for nabi_msgs/msg/NoSuchThing"):
        definitions.schema_text("nabi_msgs/msg/NoSuchThing")


def make_bag(path, definitions, n=500):
    store = get_typestore(Stores.EMPTY)
    types = {}
    for type_name in ("sensor_msgs/msg/JointState", "nabi_msgs/msg/GaitState"):
        types.update(get_types_from_msg(definitions.schema_text(type_name), type_name))
    store.register(types)
    Time, Header = store.types["builtin_interfaces/msg/Time"], store.types["std_msgs/msg/Header"]
    JointState = store.types["sensor_msgs/msg/JointState"]
    bag = BagWriter(path, chunk_size_bytes=4096)
    js = bag.add_topic("/joint_states", "sensor_msgs/msg/JointState",
                       definitions.schema_text("sensor_msgs/msg/JointState"), [qos_profile_dict(depth=10)],
                       definitions.type_hash("sensor_msgs/msg/JointState"))
    for k in range(n):
        msg = JointState(header=Header(stamp=Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000), frame_id=""),
                         name=["a"], position=np.array([float(k)]), velocity=np.array([0.0]),
                         effort=np.array([0.0]))
        bag.write(js, bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState")), 10**9 + k * 10**6)
    return bag, store


def test_bag_reads_back_in_rosbags_and_mcap(tmp_path, definitions):
    bag, store = make_bag(tmp_path / "run", definitions)
    bag.close({"note": "test"})
    meta = yaml.safe_load((tmp_path / "run" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] >= 5 and meta["storage_identifier"] == "mcap" and meta["message_count"] == 500
    with Reader(tmp_path / "run") as reader:
        (connection,) = reader.connections
        assert connection.topic == "/joint_states" and connection.msgcount == 500
        assert connection.msgdef.data.startswith(definitions.msg_text("sensor_msgs/msg/JointState").rstrip("\n"))
        positions = [store.deserialize_cdr(raw, connection.msgtype).position[0] for _, _, raw in reader.messages()]
    assert positions == [float(k) for k in range(500)]
    with open(bag.mcap_path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary.statistics.message_count == 500 and len(summary.chunk_indexes) > 1
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        assert reader.get_header().profile == "ros2"
        decoded = [d.position[0] for _, _, _, d in reader.iter_decoded_messages()]
    assert decoded == positions


def test_bag_directory_is_never_reused(tmp_path, definitions):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(BagError, match="not empty"):
        BagWriter(tmp_path / "full")
    bag, _ = make_bag(tmp_path / "once", definitions, n=3)
    bag.close()
    bag.close()  # idempotent
    with pytest.raises(BagError, match="not empty"):
        BagWriter(tmp_path / "once")


def test_a_topic_keeps_its_type(tmp_path, definitions):
    bag = BagWriter(tmp_path / "types")
    bag.add_topic("/x", "std_msgs/msg/String", definitions.schema_text("std_msgs/msg/String"))
    with pytest.raises(BagError, match="already recorded as std_msgs/msg/String"):
        bag.add_topic("/x", "std_msgs/msg/Header", definitions.schema_text("std_msgs/msg/Header"))
    bag.close()


def test_qos_values_are_checked():
    with pytest.raises(ValueError, match="best-effort"):
        qos_profile_dict(reliability="best-effort")
