"""A trial bag's integrity: a changed byte is never learned from.

rosbag2's own guarantee against a damaged file is MCAP's CRCs (one per chunk, one over the data
section), which its MCAP writer computes; rosbags writes neither, and sqlite3 has none. So every
bag our writers make is *sealed*: after the bag is closed (and ``ros_distro`` set), the SHA-256 of
each data file and of the metadata itself are written into metadata.yaml's ``custom_data`` under
``ilc.digest``. Before a bag is read, :func:`verify_bag` checks, in this order:

1. a seal (``ilc.digest``): every data file, and the metadata (parsed, without the seal, as
   canonical JSON: a lie about counts, types, storage, version, duration or our custom data
   changes it, a re-indented file does not), must hash to what it records;
2. otherwise, MCAP CRCs where the bag has them (a rosbag2-written MCAP): each chunk's CRC and
   the data section's CRC, checked by the ``mcap`` library;
3. otherwise the bag is *unverified* (a user's own recording without CRCs, a sqlite3 bag of
   another writer): it is read, and the caller says so, or refuses it (``require_digest``).

A check that fails raises :class:`TrialBagError` naming the file and the check.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import io
import json
import os
import pathlib
from typing import Dict, Mapping, Optional

import yaml
from ruamel.yaml import YAML

from ilc_core.trial_bag.schema import TrialBagError

DIGEST_KEY = "ilc.digest"
ALGORITHM = "sha256"
_CHUNK_BYTES = 1 << 20


class Integrity(enum.Enum):
    """How a bag's content was vouched for."""

    SEALED = "sealed"            # our writer's digest of every file matched
    MCAP_CRC = "mcap_crc"        # the MCAP chunk / data section CRCs matched
    UNVERIFIED = "unverified"    # nothing to check against


@dataclasses.dataclass(frozen=True)
class BagIntegrity:
    """The outcome of :func:`verify_bag` for a bag that passed (a failing one raises)."""

    status: Integrity
    detail: str

    @property
    def verified(self) -> bool:
        return self.status is not Integrity.UNVERIFIED


def _file_digest(path: pathlib.Path) -> str:
    digest = hashlib.new(ALGORITHM)
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(_CHUNK_BYTES), b""):
            digest.update(block)
    return digest.hexdigest()


def _metadata_digest(information: Mapping) -> str:
    """The digest of the bag's metadata as parsed, without the seal itself."""
    unsealed = dict(information)
    custom = dict(unsealed.get("custom_data") or {})
    custom.pop(DIGEST_KEY, None)
    unsealed["custom_data"] = custom
    text = json.dumps(unsealed, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.new(ALGORITHM, text.encode()).hexdigest()


# libyaml's parser where PyYAML has it: the pure-Python one takes 0.1 s for a trial bag's metadata
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_metadata(path) -> dict:
    """The ``rosbag2_bagfile_information`` mapping of a bag's metadata.yaml; TrialBagError when it
    cannot be read."""
    bag = pathlib.Path(path)
    try:
        information = yaml.load((bag / "metadata.yaml").read_text(encoding="utf-8"),
                                Loader=_SAFE_LOADER)["rosbag2_bagfile_information"]
    except (OSError, UnicodeDecodeError, yaml.YAMLError, TypeError, KeyError) as error:
        reason = " ".join(str(error).split())  # the YAML scanner's message spans lines
        raise TrialBagError(f"{bag}: metadata.yaml cannot be read ({type(error).__name__}: "
                            f"{reason})") from None
    if not isinstance(information, dict):
        raise TrialBagError(f"{bag}: metadata.yaml has no rosbag2_bagfile_information mapping")
    return information


def data_files(bag: pathlib.Path, information: Mapping) -> Dict[str, pathlib.Path]:
    """name -> path of the data files metadata.yaml lists; a listed name that is not a plain file
    name inside the bag directory (``../x``, ``/etc/passwd``) is refused, never opened."""
    names = information.get("relative_file_paths")
    if (not isinstance(names, list) or not names
            or not all(isinstance(name, str) for name in names)):
        raise TrialBagError(f"{bag}: metadata.yaml lists no data files (relative_file_paths)")
    files = {}
    for name in names:
        if name in ("", ".", "..") or pathlib.PurePath(name).name != name or "\\" in name:
            raise TrialBagError(f"{bag}: metadata.yaml names the data file {name!r}, which is not "
                                "a file inside the bag directory: refused")
        files[name] = bag / name
    return files


def write_metadata(bag: pathlib.Path, information: Mapping) -> None:
    """``information`` as the bag's metadata.yaml, in rosbags' layout, replaced atomically."""
    dumper = YAML(typ="safe")
    dumper.default_flow_style = False  # as rosbags writes metadata.yaml
    text = io.StringIO()
    dumper.dump({"rosbag2_bagfile_information": dict(information)}, text)
    metadata = pathlib.Path(bag) / "metadata.yaml"
    temporary = metadata.with_name(f".metadata.yaml.{os.getpid()}.partial")
    temporary.write_text(text.getvalue(), encoding="utf-8")
    os.replace(temporary, metadata)


def seal_bag(path) -> str:
    """Write the digest of every data file and of the metadata into ``path``'s metadata.yaml
    (custom_data ``ilc.digest``); returns the value. Call it on a closed bag, after every other
    change to it. metadata.yaml is replaced atomically, and keeps rosbags' layout."""
    bag = pathlib.Path(path)
    information = load_metadata(bag)
    files = {name: _file_digest(file) for name, file in data_files(bag, information).items()}
    seal = json.dumps({"algorithm": ALGORITHM, "metadata": _metadata_digest(information),
                       "files": files}, sort_keys=True)
    information["custom_data"] = dict(information.get("custom_data") or {}, **{DIGEST_KEY: seal})
    write_metadata(bag, information)
    return seal


def _verify_seal(bag: pathlib.Path, information: Mapping, seal_text: str) -> BagIntegrity:
    try:
        seal = json.loads(seal_text)
        algorithm, metadata, files = seal["algorithm"], seal["metadata"], dict(seal["files"])
    except (ValueError, KeyError, TypeError) as error:
        raise TrialBagError(f"{bag}: metadata.yaml's {DIGEST_KEY} is damaged "
                            f"({type(error).__name__}: {error}): refused") from None
    if algorithm != ALGORITHM:
        raise TrialBagError(f"{bag}: {DIGEST_KEY} uses {algorithm!r}, this reader checks "
                            f"{ALGORITHM}: refused")
    if _metadata_digest(information) != metadata:
        raise TrialBagError(f"{bag}: metadata.yaml does not match its {ALGORITHM} digest "
                            f"({DIGEST_KEY}): the metadata changed after the bag was written: "
                            "refused")
    listed = data_files(bag, information)
    if set(listed) != set(files):
        raise TrialBagError(f"{bag}: metadata.yaml lists the data files {sorted(listed)}, its "
                            f"digest {sorted(files)}: refused")
    for name, file in listed.items():
        if not file.is_file():
            raise TrialBagError(f"{bag}: the data file {name} is missing: refused")
        if _file_digest(file) != files[name]:
            raise TrialBagError(f"{bag}: {name} does not match its {ALGORITHM} digest "
                                f"({DIGEST_KEY} in metadata.yaml): the file changed after the bag "
                                "was written: refused")
    return BagIntegrity(Integrity.SEALED,
                        f"{ALGORITHM} of {', '.join(sorted(listed))} and metadata.yaml match")


def _verify_mcap_crcs(file: pathlib.Path) -> int:
    """How many CRCs of ``file`` (chunks, data section) were checked; raises on a mismatch or on a
    file the mcap library cannot walk to its end."""
    from mcap.records import Chunk, DataEnd
    from mcap.stream_reader import StreamReader, breakup_chunk
    checked = 0
    try:
        with open(file, "rb") as stream:
            for record in StreamReader(stream, validate_crcs=True, emit_chunks=True).records:
                if isinstance(record, Chunk) and record.uncompressed_crc:
                    breakup_chunk(record, validate_crc=True)
                    checked += 1
                elif isinstance(record, DataEnd) and record.data_section_crc:
                    checked += 1  # StreamReader compared it with the bytes it read
    except Exception as error:  # mcap, zstandard and lz4 raise several kinds for a damaged file
        raise TrialBagError(f"{file.parent}: {file.name} fails its MCAP check "
                            f"({type(error).__name__}: {error}): refused") from None
    return checked


def verify_bag(path, require_digest: bool = False,
               information: Optional[Mapping] = None) -> BagIntegrity:
    """Check a bag before it is read (see the module's docstring); raises TrialBagError naming the
    file and the check that failed, or, with ``require_digest``, for a bag without a seal.
    ``information``: the bag's metadata as :func:`load_metadata` read it, if the caller has it."""
    bag = pathlib.Path(path)
    information = load_metadata(bag) if information is None else information
    custom = information.get("custom_data") or {}
    seal = custom.get(DIGEST_KEY) if isinstance(custom, dict) else None
    if seal is not None:
        return _verify_seal(bag, information, str(seal))
    if require_digest:
        raise TrialBagError(f"{bag}: the bag carries no {DIGEST_KEY} (it was not written by the "
                            "ILC controller or ilc simulate --record), and trial.require_digest "
                            "is set: refused")
    mcaps = [file for file in data_files(bag, information).values()
             if file.suffix == ".mcap" and file.is_file()]
    checked = sum(_verify_mcap_crcs(file) for file in mcaps)
    if checked:
        return BagIntegrity(Integrity.MCAP_CRC, f"{checked} MCAP CRC(s) match")
    return BagIntegrity(Integrity.UNVERIFIED,
                        "the bag carries no digest and no CRC: its content cannot be checked")
