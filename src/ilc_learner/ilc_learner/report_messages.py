"""The learner's typed reports (ilc_core.learning.records) as ilc_msgs messages, field by
field."""

from __future__ import annotations

import math

from ilc_msgs.msg import ConvergenceCertificate, FrequencyBand, JointCertificate, TrialReport

from ilc_core.learning import Action, CertificateRecord, LearningReport

ACTIONS = {Action.UPDATED: TrialReport.ACTION_UPDATED, Action.HELD: TrialReport.ACTION_HELD,
           Action.REJECTED: TrialReport.ACTION_REJECTED,
           Action.ROLLED_BACK: TrialReport.ACTION_ROLLED_BACK}
VERDICTS = {"converges_monotonically": ConvergenceCertificate.VERDICT_CONVERGES_MONOTONICALLY,
            "converges": ConvergenceCertificate.VERDICT_CONVERGES,
            "may_diverge": ConvergenceCertificate.VERDICT_MAY_DIVERGE}


def _number(value) -> float:
    return math.nan if value is None else float(value)


def _bands(bands):
    return [FrequencyBand(low_hz=float(low), high_hz=float(high)) for low, high in bands]


def certificate_message(record: CertificateRecord) -> ConvergenceCertificate:
    if record is None:
        return ConvergenceCertificate(verdict=ConvergenceCertificate.VERDICT_UNKNOWN,
                                      summary="no certificate")
    return ConvergenceCertificate(
        verdict=VERDICTS.get(record.verdict, ConvergenceCertificate.VERDICT_UNKNOWN),
        summary=record.summary,
        margin_threshold=float(record.margin), worst_contraction=float(record.worst_contraction),
        worst_contraction_hz=_number(record.worst_contraction_hz),
        contraction_margin=1.0 - float(record.worst_contraction),
        joints=[JointCertificate(
            joint_name=entry.joint_name, model_name=entry.model_name,
            verdict=VERDICTS.get(entry.verdict, JointCertificate.VERDICT_UNKNOWN),
            max_contraction=float(entry.max_contraction),
            max_contraction_hz=_number(entry.max_contraction_hz),
            bands_above_one=_bands(entry.bands_above_one),
            bands_above_margin=_bands(entry.bands_above_margin),
            lifted_spectral_radius=_number(entry.lifted_spectral_radius),
            lifted_max_singular_value=_number(entry.lifted_max_singular_value))
            for entry in record.joints])


def report_message(report: LearningReport, stamp) -> TrialReport:
    message = TrialReport(
        trial_index=int(report.trial_index), bag_path=report.bag_path,
        joint_names=list(report.joint_names),
        rms_error=[float(v) for v in report.rms_error],
        max_abs_error=[float(v) for v in report.max_abs_error],
        action=ACTIONS[report.action], action_reason=report.reason, notes=list(report.notes),
        # the memory served next: the trial it was learned for
        next_memory_trial_index=int(report.memory_in_force),
        certificate=certificate_message(report.certificate))
    floor = report.floor
    if floor is not None:  # no estimate yet: the arrays stay empty
        message.floor_rms = [float(v) for v in floor.floor_rms]
        message.nonrepeating_rms = [float(v) for v in floor.nonrepeating_rms]
        message.nonrepeating_rms_low = [float(v) for v in floor.nonrepeating_rms_low]
        message.nonrepeating_rms_high = [float(v) for v in floor.nonrepeating_rms_high]
        message.repeating_rms = [float(v) for v in floor.repeating_rms]
        message.at_floor = [bool(v) for v in report.at_floor]
        message.floor_trials = int(floor.trials_used)
        message.floor_error_norm_spread = float(floor.error_norm_spread)
    message.header.stamp = stamp
    return message
