"""The real TyRex recordings that the IMU pipeline's tests read (../shared/data beside the checkout)."""

from pathlib import Path

TYREX_IOS = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real_imu" / "tyrex" / "ios"
TEXTING = TYREX_IOS / "Guillaume_iPhone5_NoDist_Texting"
SWINGING = TYREX_IOS / "Guillaume_iPhone5_NoDist_Swinging"
