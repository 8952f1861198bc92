"""``ilc learn`` on a user's ros2_control recording (``ros2 bag record /joint_states
/<jtc>/controller_state``, see ilc_core.trial_bag.controller_state): such a bag holds only the
trajectory the arm tracked, q_d + mu_k, so it is read against what the store served: it is the
trial the store expects next, and mu_k is the memory in force. A bag that cannot be learned from
(another trajectory, a joint missing, NaNs, damage) stops the command with the reason and changes
nothing in the store: that trial is still the next one, for a bag recorded again.
"""

from __future__ import annotations

import pathlib
from typing import Optional

from ilc_core.learning.admission import played_trajectory
from ilc_core.trial import ILCInputError
from ilc_core.trial_bag import controller_state_topic, read_trial_bag
from ilc_core.trial_bag.integrity import load_metadata


def add_argument(parser) -> None:
    parser.add_argument("--controller-state", metavar="TOPIC",
                        help="the control_msgs/msg/JointTrajectoryControllerState topic of a "
                             "ros2_control recording to learn from (default: the bag's only one)")


def recording_topic(bag, topic: Optional[str]) -> Optional[str]:
    """The controller_state topic of ``bag`` when it is a ros2_control recording, else None."""
    path = pathlib.Path(bag)
    if not (path / "metadata.yaml").is_file():
        return None  # not a bag: the session says so
    try:
        information = load_metadata(path)
    except ILCInputError:
        return None  # damaged metadata: the session rejects the bag, saying why
    return controller_state_topic(path, information, topic)


def learn_one(session, bag, topic: Optional[str], dry_run: bool):
    """The report of learning from one bag: a ros2_control recording against the memory in
    force, any other bag as the learner node learns it."""
    found = recording_topic(bag, topic)
    if found is None:
        return session.learn_bag(bag, dry_run=dry_run)
    played = played_trajectory(session.scenario, session.store)
    try:
        record = read_trial_bag(bag, played=played, controller_state_topic_name=found,
                                require_digest=session.require_digest)
    except ILCInputError as error:
        raise ILCInputError(f"{bag}: not learned (the store is unchanged; trial "
                            f"{played.trial_index} is still the next): {error}") from None
    return session.learn_trial(record.trial, record.memory, str(bag), dry_run,
                               bag_notes=record.notes)
