"""A changed byte is never learned from: our writers seal every bag (the digest of each file and of
the metadata, in custom_data), the readers check the seal, or rosbag2's MCAP CRCs, before reading;
a bag with neither is read with a note, or refused under require_digest."""

import json
import random
import struct

import numpy as np
import pytest
import yaml

from learning_cases import recording_of, short_1989, simulated, write_bag
from ilc_core.learning import Action, LearningSession
from ilc_core.trial import Memory
from ilc_core.trial_bag import TrialBagError, read_trial_bag, write_trial_bag
from ilc_core.trial_bag.integrity import (DIGEST_KEY, Integrity, seal_bag, verify_bag,
                                          write_metadata)
from ilc_core.trial_bag.mutations import data_file, rewrite_as_rosbag2_mcap, unseal_bag


@pytest.fixture(scope="module")
def scenario():
    return short_1989()


@pytest.fixture(scope="module")
def first_trial(scenario):
    plant = scenario.plant
    memory = Memory.zeros(plant.joint_names, plant.sample_period, plant.reference.n_samples,
                          injection=plant.loop.injection, trial_index=1)
    return simulated(scenario, memory, 1), memory


def bag_of(directory, first_trial):
    """Trial 1's bag in ``directory``, as the controller writes it."""
    trial, memory = first_trial
    directory.mkdir(parents=True, exist_ok=True)
    return write_bag(directory, trial, memory)


def same_trial(a, b):
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in
               ("reference", "position", "velocity", "feedforward", "feedback_effort",
                "command")) and \
        a.joint_names == b.joint_names and a.trial_index == b.trial_index


def test_a_written_bag_is_sealed_and_reads_as_sealed(tmp_path, first_trial):
    bag = bag_of(tmp_path, first_trial)
    custom = yaml.safe_load(
        (bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    seal = json.loads(custom[DIGEST_KEY])
    assert seal["algorithm"] == "sha256" and set(seal["files"]) == {f"{bag.name}.mcap"}
    record = read_trial_bag(bag)
    assert record.integrity.status is Integrity.SEALED and record.notes == []


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_any_changed_byte_of_a_sealed_bag_is_refused_naming_the_file(tmp_path, first_trial,
                                                                     storage):
    trial, memory = first_trial
    bag = write_trial_bag(tmp_path / "trial_0001", recording_of(trial, memory), storage)
    file = data_file(bag)
    original = file.read_bytes()
    rng = random.Random(7)
    for offset in sorted(rng.sample(range(len(original)), 25)):
        changed = bytearray(original)
        changed[offset] ^= 1 << rng.randrange(8)
        file.write_bytes(bytes(changed))
        with pytest.raises(TrialBagError, match=rf"{file.name} does not match its sha256 digest"):
            read_trial_bag(bag)
    file.write_bytes(original[:len(original) // 3])  # half-written
    with pytest.raises(TrialBagError, match="does not match its sha256 digest"):
        read_trial_bag(bag)


def test_the_metadata_is_sealed_by_its_meaning_not_its_layout(tmp_path, first_trial):
    bag = bag_of(tmp_path, first_trial)
    information = yaml.safe_load(
        (bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (bag / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": information},
                                                      indent=4))
    assert verify_bag(bag).status is Integrity.SEALED  # re-indented, the same metadata
    information["topics_with_message_count"][0]["message_count"] += 1
    write_metadata(bag, information)
    with pytest.raises(TrialBagError, match="metadata.yaml does not match its sha256 digest"):
        read_trial_bag(bag)


def test_a_data_file_named_outside_the_bag_is_never_opened(tmp_path, first_trial):
    bag = unseal_bag(bag_of(tmp_path, first_trial))
    information = yaml.safe_load(
        (bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for name in ("../../../etc/passwd", "/etc/passwd", ".."):
        information["relative_file_paths"] = [name]
        write_metadata(bag, information)
        with pytest.raises(TrialBagError, match="which is not a file inside the bag directory"):
            read_trial_bag(bag)
        with pytest.raises(TrialBagError, match="not a file inside"):
            seal_bag(bag)


def chunk_payloads(data: bytes):
    """(start, end) of the compressed records inside each MCAP Chunk record of ``data``."""
    offset, spans = 8, []  # after the magic
    while offset + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, offset)
        body = offset + 9
        if opcode == 0x06:  # Chunk: start, end, uncompressed size, crc, compression, records
            (name_length,) = struct.unpack_from("<I", data, body + 28)
            records = body + 32 + name_length + 8
            spans.append((records, body + length))
        offset = body + length
    return spans


def test_a_rosbag2_mcap_is_checked_by_its_crcs(tmp_path, first_trial):
    bag = rewrite_as_rosbag2_mcap(bag_of(tmp_path, first_trial))
    reference = read_trial_bag(bag)
    assert reference.integrity.status is Integrity.MCAP_CRC and reference.notes == []
    file = data_file(bag)
    original = file.read_bytes()
    spans = chunk_payloads(original)
    assert len(spans) > 1
    rng = random.Random(3)
    for _ in range(30):  # a flip in the compressed messages of a chunk
        start, end = rng.choice(spans)
        changed = bytearray(original)
        changed[rng.randrange(start, end)] ^= 1 << rng.randrange(8)
        file.write_bytes(bytes(changed))
        with pytest.raises(TrialBagError, match=f"{file.name} fails its MCAP check"):
            read_trial_bag(bag)
    # anywhere: refused, or nothing read changed
    for offset in rng.sample(range(64, len(original) - 64), 30):
        changed = bytearray(original)
        changed[offset] ^= 1 << rng.randrange(8)
        file.write_bytes(bytes(changed))
        try:
            record = read_trial_bag(bag)
        except TrialBagError:
            continue
        assert same_trial(record.trial, reference.trial)


def test_an_unverified_bag_is_learned_with_a_note_or_refused_when_a_digest_is_required(
        tmp_path, scenario, first_trial):
    bag = unseal_bag(bag_of(tmp_path / "bags", first_trial))
    record = read_trial_bag(bag)
    assert record.integrity.status is Integrity.UNVERIFIED
    assert record.notes == ["unverified bag: the bag carries no digest and no CRC: its content "
                            "cannot be checked " "(trial.require_digest refuses such bags)"]
    report = LearningSession(scenario, tmp_path / "store").learn_bag(bag)
    assert report.action is Action.UPDATED and report.notes[0].startswith("unverified bag:")

    strict = LearningSession(scenario, tmp_path / "strict", require_digest=True)
    report = strict.learn_bag(bag)
    assert report.action is Action.REJECTED
    assert ("carries no ilc.digest" in report.reason
            and "trial.require_digest is set" in report.reason)
    assert strict.store.state.memories == () and strict.memory_for(2).memory_id == 0


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_zstd_compressed_bag_reads_as_the_same_trial_and_is_sealed_too(tmp_path, first_trial,
                                                                         storage):
    trial, memory = first_trial
    plain = read_trial_bag(write_trial_bag(tmp_path / "plain" / "trial_0001",
                                           recording_of(trial, memory), storage))
    bag = write_trial_bag(tmp_path / "zstd" / "trial_0001", recording_of(trial, memory), storage,
                          compression="zstd")
    information = yaml.safe_load(
        (bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    suffix = ".mcap" if storage == "mcap" else ".db3"
    assert (information["compression_mode"] == "file"
            and information["compression_format"] == "zstd")
    assert information["relative_file_paths"] == [f"trial_0001{suffix}.zstd"]
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", f"trial_0001{suffix}.zstd"]
    compressed_size = (bag / f"trial_0001{suffix}.zstd").stat().st_size
    assert compressed_size < 0.5 * next((tmp_path / "plain"
                                         / "trial_0001").glob(f"*{suffix}")).stat().st_size
    record = read_trial_bag(bag)
    assert record.integrity.status is Integrity.SEALED and same_trial(record.trial, plain.trial)
    file = bag / f"trial_0001{suffix}.zstd"
    data = bytearray(file.read_bytes())
    data[len(data) // 2] ^= 0x10
    file.write_bytes(bytes(data))
    with pytest.raises(TrialBagError, match=rf"trial_0001{suffix}.zstd does not match its sha256 "
                       r"digest"):
        read_trial_bag(bag)
    with pytest.raises(TrialBagError, match="compression must be one of"):
        write_trial_bag(tmp_path / "bad", recording_of(trial, memory), storage, compression="lz4")
