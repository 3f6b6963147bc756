"""Turning encoder distances into decisions: sequential evidence, the open-set rule, calibration.

Pure code over arrays and dictionaries; the encoders and the Zenoh receiver live elsewhere.
"""

from vehicle_sdk.matching.decisions import Decision
from vehicle_sdk.matching.evidence import EvidenceOptions, SequentialEvidence, WindowVerdict

__all__ = ["Decision", "EvidenceOptions", "SequentialEvidence", "WindowVerdict"]
