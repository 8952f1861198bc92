"""Our own trial bags in bulk (trial_bag.mcap_bulk, mcap_bulk_writer): the bulk writer writes the
very bytes rosbags' Writer writes message by message, the bulk reader reads what rosbags' Reader
reads to the last bit, bags of other layouts fall back to rosbags, and a damaged bag is refused
by its seal, for the same reason, before the bulk reader sees a byte of it."""

import random
import shutil
import struct

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader

from ilc_core.trial import Memory, MemoryProvenance
from ilc_core.trial_bag import (BagMessage, TrialBagError, TrialRecording, read_trial_bag,
                                typestore, write_trial_bag)
from ilc_core.trial_bag import mcap_bulk
from ilc_core.trial_bag.integrity import Integrity, load_metadata, seal_bag, verify_bag
from ilc_core.trial_bag.mutations import data_file, mutate, rewrite_as_rosbag2_mcap
from ilc_formats.joint_state_cdr import serialize_joint_states

JOINTS, MOTORS, PERIOD = ("joint2", "joint3"), ("motor2", "motor3"), 4e-4


def recording(n=300, injection="effort", outcome="complete", n_recorded=None, seed=0,
              raw_lengths_vary=False, extra=False) -> TrialRecording:
    """A trial with random values (every bit matters), custom data, a memory with provenance;
    optionally the robot's own joint states (links and motors, some longer) and a trajectory."""
    rng = np.random.default_rng(seed)
    series = lambda: rng.standard_normal((n, 2))  # noqa: E731
    memory = Memory(JOINTS, PERIOD, series(), trial_index=3, injection=injection,
                    provenance=MemoryProvenance(law="de_luca_paesano_ulivi",
                                                source_trial_index=2,
                                                source_bags=("/bags/trial_0002",), learner="test",
                                                details={"alpha": "0.25"}))
    stamps = 5_000_000_000 + np.arange(n, dtype=np.int64) * 400_000
    raw = None
    if raw_lengths_vary:  # an elastic arm's states, every seventh with one joint more
        raw = [serialize_joint_states(JOINTS + MOTORS + (("extra",) if i % 7 == 0 else ()),
                                      stamps[i:i + 1], rng.standard_normal((1, 5 if i % 7 == 0
                                                                            else 4)))[0]
               for i in range(n)]
    messages = ()
    if extra:
        store = typestore()
        trajectory = store.types["trajectory_msgs/msg/JointTrajectory"]
        header = store.types["std_msgs/msg/Header"]
        stamp = store.types["builtin_interfaces/msg/Time"]
        data = bytes(store.serialize_cdr(trajectory(header(stamp(5, 0), ""), list(JOINTS), []),
                                         "trajectory_msgs/msg/JointTrajectory"))
        messages = (BagMessage("/arm_controller/joint_trajectory",
                               "trajectory_msgs/msg/JointTrajectory", int(stamps[0]), data),)
    return TrialRecording(3, JOINTS, JOINTS, PERIOD, n, stamps, series(), series(), series(),
                          series(), series(), memory.values, series(), memory, injection,
                          n if n_recorded is None else n_recorded, joint_states_raw=raw,
                          outcome=outcome, abort_reason="" if outcome == "complete" else "test",
                          extra_custom_data={"ilc.controller": "pd", "ilc.node": "/test"},
                          extra_messages=messages)


CASES = {
    "complete": dict(),
    "position_reference": dict(injection="position_reference", seed=1),
    "aborted": dict(outcome="aborted", n_recorded=170, seed=2),
    "several_chunks": dict(n=4000, seed=3),  # 2.6 MB: three chunks, split inside a sample
    "robot_states_of_varying_length": dict(raw_lengths_vary=True, seed=4),
    "with_a_trajectory": dict(extra=True, seed=5),
}


@pytest.fixture
def spy(monkeypatch):
    """Whether each read used the bulk reader (True), fell back (False), or never got to it."""
    opened = []
    original = mcap_bulk.BulkMcapReader.open.__func__

    def watched(cls, *args, **kwargs):
        reader = original(cls, *args, **kwargs)
        opened.append(reader is not None)
        return reader
    monkeypatch.setattr(mcap_bulk.BulkMcapReader, "open", classmethod(watched))
    return opened


def general_read(monkeypatch, bag, **options):
    """The bag read through rosbags only (as before the bulk reader)."""
    with monkeypatch.context() as patch:
        patch.setattr(mcap_bulk.BulkMcapReader, "open", classmethod(lambda cls, *a: None))
        return read_trial_bag(bag, allow_aborted=True, **options)


def rosbags_messages(bag):
    """[(topic, log time, data)] of every message, as rosbags' Reader yields them."""
    with Reader(bag) as reader:
        return [(c.topic, log, bytes(raw)) for c, log, raw in reader.messages()]


def assert_identical(a, b, same_bag=True):
    """Two TrialRecords equal to the last bit: every array, the memory, all metadata (but the
    seal and how it was checked, unless ``same_bag``)."""
    for field in ("reference", "position", "velocity", "reference_velocity", "feedforward",
                  "feedback_effort", "command"):
        x, y = getattr(a.trial, field), getattr(b.trial, field)
        assert (x is None) == (y is None), field
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), field
    for field in ("joint_names", "sample_period", "trial_index", "injection"):
        assert getattr(a.trial, field) == getattr(b.trial, field), field
    assert a.memory.values.tobytes() == b.memory.values.tobytes()
    assert (a.memory.trial_index, a.memory.injection, a.memory.provenance) == (
        b.memory.trial_index, b.memory.injection, b.memory.provenance)
    assert (a.outcome, a.abort_reason, a.n_samples_planned, a.notes) == (
        b.outcome, b.abort_reason, b.n_samples_planned, b.notes)
    if same_bag:
        assert (a.custom_data, a.integrity) == (b.custom_data, b.integrity)
    else:
        unsealed = [{k: v for k, v in r.custom_data.items() if k != "ilc.digest"} for r in (a, b)]
        assert unsealed[0] == unsealed[1]


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_bulk_writer_writes_the_bytes_rosbags_writes_message_by_message(tmp_path, case):
    written = recording(**CASES[case])
    bulk = write_trial_bag(tmp_path / "bulk" / "trial_0003", written)
    general = write_trial_bag(tmp_path / "general" / "trial_0003", written, bulk=False)
    for name in ("trial_0003.mcap", "metadata.yaml"):
        assert (bulk / name).read_bytes() == (general / name).read_bytes(), name
    assert verify_bag(bulk).status is Integrity.SEALED


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_bulk_reader_reads_what_rosbags_reads_to_the_last_bit(tmp_path, monkeypatch, spy,
                                                                  case):
    written = recording(**CASES[case])
    bag = write_trial_bag(tmp_path / "trial_0003", written)
    record = read_trial_bag(bag, allow_aborted=True)
    assert spy == [True]  # read in bulk
    assert_identical(record, general_read(monkeypatch, bag))
    assert record.integrity.status is Integrity.SEALED
    # and against the bag rosbags wrote message by message
    reference = write_trial_bag(tmp_path / "general" / "trial_0003", written, bulk=False)
    assert_identical(record, general_read(monkeypatch, reference), same_bag=False)
    n = written.n_recorded
    assert record.trial.reference.tobytes() == np.asarray(written.reference_position)[:n].tobytes()
    # every topic, tracking_error and the trajectory included, message for message as rosbags
    bulk = mcap_bulk.BulkMcapReader.open(bag, load_metadata(bag), verify_bag(bag))
    assert [(c.topic, log, raw) for c, log, raw in bulk.messages(bulk.connections)] == \
        rosbags_messages(bag)
    for connection in bulk.connections:
        table = bulk.table([connection])
        raws = [raw for _, _, raw in bulk.messages([connection])]
        if table is not None:
            assert [row.tobytes() for row in table.table] == raws, connection.topic
        else:  # only the robot's own states of varying length are not one table
            assert connection.topic == "/joint_states" and case == "robot_states_of_varying_length"
    assert record.trial.feedforward.tobytes() == np.asarray(written.feedforward)[:n].tobytes()


def test_the_joint_order_asked_for_reads_the_same_in_bulk(tmp_path, monkeypatch, spy):
    bag = write_trial_bag(tmp_path / "trial_0003", recording(seed=6))
    ordered = ("joint3", "joint2")
    assert_identical(read_trial_bag(bag, joint_names=ordered),
                     general_read(monkeypatch, bag, joint_names=ordered))
    assert spy == [True]


def test_other_layouts_fall_back_to_rosbags(tmp_path, monkeypatch, spy):
    written = recording(seed=7)
    original = write_trial_bag(tmp_path / "mcap" / "trial_0003", written)
    expected = general_read(monkeypatch, original)
    bags = {"zstd": write_trial_bag(tmp_path / "zstd" / "trial_0003", written,
                                    compression="zstd"),
            "sqlite3": write_trial_bag(tmp_path / "sqlite3" / "trial_0003", written, "sqlite3")}
    # rosbag2's layout (zstd chunks, CRCs), sealed again: ours by the seal, not by the layout
    bags["zstd_chunks"] = shutil.copytree(original, tmp_path / "chunks" / "trial_0003")
    rewrite_as_rosbag2_mcap(bags["zstd_chunks"])
    seal_bag(bags["zstd_chunks"])
    # a record the bulk reader does not know (a user opcode in place of the first schema)
    bags["unknown_opcode"] = shutil.copytree(original, tmp_path / "opcode" / "trial_0003")
    file = data_file(bags["unknown_opcode"])
    data = bytearray(file.read_bytes())
    with open(file, "rb") as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[0]
    first_record = chunk.chunk_start_offset + 9 + 28 + 4 + 8
    assert data[first_record] == 0x03
    data[first_record] = 0x80
    file.write_bytes(bytes(data))
    seal_bag(bags["unknown_opcode"])
    for name, bag in bags.items():
        spy.clear()
        record = read_trial_bag(bag)
        assert spy == [False], name  # the general path
        assert record.integrity.status is Integrity.SEALED, name
        assert_identical(record, general_read(monkeypatch, bag))
        assert_identical(record, expected, same_bag=False)


@pytest.mark.parametrize("kind, seed", [("truncate", 1), ("truncate", 2),
                                        ("bit_flip_anywhere", 3), ("bit_flip_tail", 4),
                                        ("byte_run", 5), ("metadata_count_lie", 6),
                                        ("nan_inf", 7)])
def test_a_damaged_bag_is_refused_by_its_seal_before_the_bulk_reader_opens_it(
        tmp_path, monkeypatch, spy, kind, seed):
    original = write_trial_bag(tmp_path / "trial_0003", recording(n=2000, seed=8))
    bag = tmp_path / "case" / "trial_0003"
    mutate(original, bag, kind, random.Random(seed))
    with pytest.raises(TrialBagError) as bulk:
        read_trial_bag(bag)
    assert spy == []  # the seal refused it first
    with pytest.raises(TrialBagError) as general:
        general_read(monkeypatch, bag)
    assert str(bulk.value) == str(general.value) and "digest" in str(bulk.value)


def test_bulk_written_bags_read_with_rosbags_and_the_mcap_library_checking_crcs(tmp_path):
    written = recording(n=4000, seed=9, extra=True)
    bulk = write_trial_bag(tmp_path / "bulk" / "trial_0003", written)
    general = write_trial_bag(tmp_path / "general" / "trial_0003", written, bulk=False)

    def through_any_reader(bag):
        with AnyReader([bag], default_typestore=typestore()) as reader:
            return [(c.topic, log, bytes(raw)) for c, log, raw in reader.messages()]

    expected = rosbags_messages(general)
    assert len(expected) == 6 * 4000 + 2
    assert rosbags_messages(bulk) == expected and through_any_reader(bulk) == expected
    with open(data_file(bulk), "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        messages = [(channel.topic, message.log_time, message.data)
                    for _, channel, message in reader.iter_messages(log_time_order=True)]
    assert sorted(messages) == sorted(expected)
    assert summary.statistics.message_count == len(expected)
    assert len(summary.chunk_indexes) >= 3
    # the mcap library's own (streamed, every record) reading too
    from mcap.stream_reader import StreamReader
    with open(data_file(bulk), "rb") as stream:
        assert sum(1 for record in StreamReader(stream, validate_crcs=True).records
                   if type(record).__name__ == "Message") == len(expected)


def test_the_bulk_parser_refuses_records_that_lie_about_themselves(tmp_path):
    """Below the seal: a sealed file whose message index points at the wrong place (which only
    a broken writer could make) is not read in bulk."""
    bag = write_trial_bag(tmp_path / "trial_0003", recording(seed=10))
    file = data_file(bag)
    with open(file, "rb") as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[0]
    data = bytearray(file.read_bytes())
    position = chunk.message_index_offsets[1] + 9 + 2 + 4 + 8  # first offset of channel 1
    (offset,) = struct.unpack_from("<Q", data, position)
    struct.pack_into("<Q", data, position, offset + 1)
    file.write_bytes(bytes(data))
    seal_bag(bag)
    information = load_metadata(bag)
    assert mcap_bulk.BulkMcapReader.open(bag, information, verify_bag(bag)) is None


@pytest.mark.parametrize("fields", [(True, True, False), (False, False, True), (True, False, True),
                                    (False, False, False)])
def test_the_bulk_writers_tables_hold_the_messages_serialize_joint_states_gives(fields):
    from ilc_formats.joint_state_cdr import joint_state_table
    rng = np.random.default_rng(11)
    stamps = np.arange(50, dtype=np.int64) * 1_234_567 + 3_000_000_000
    arrays = [rng.standard_normal((50, 3)) if wanted else None for wanted in fields]
    names = ("a", "bb", "ccc")
    table = joint_state_table(names, stamps, *arrays)
    assert [row.tobytes() for row in table] == serialize_joint_states(names, stamps, *arrays)
