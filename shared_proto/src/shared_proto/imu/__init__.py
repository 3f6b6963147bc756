"""The one IMU pipeline: what an ``ImuBatch`` carries and how it is made from raw phone samples.

    raw samples -> units and sign (samples) -> checks -> boot clock to UTC (clock)
        -> 100 Hz UTC grid (grid) -> low-pass (filters)          [pipeline: the streaming object]

The phone runs it live (``phone_sdk.PhoneSender``); the vehicle and training run it over recordings
(:func:`shared_proto.imu.pipeline.process_csv`, file adapters in :mod:`shared_proto.imu.recording`), so
an offline replay equals what the live phone sent, sample for sample. :mod:`shared_proto.imu.motion`
is the motion-sufficiency rule of both sides. numpy only.
"""
