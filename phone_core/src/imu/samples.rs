//! The one internal motion type and the converters from each platform into it (`shared_proto.imu.samples`).
//!
//! Inside the core (and on the wire) acceleration is the *physical* acceleration of the phone with gravity
//! removed, m/s², device frame (x right of the screen, y toward its top, z out of it); rotation rate is
//! rad/s in the same frame. Core Motion's `userAcceleration` is the NEGATIVE of that, in g; Android's
//! `TYPE_LINEAR_ACCELERATION` already has the physical sign, in m/s².

/// 1 g in m/s² (the unit Core Motion reports accelerations in).
pub const STANDARD_GRAVITY_MPS2: f64 = 9.80665;

/// One raw sample after unit conversion, before any check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RawSample {
    /// Sensor time since boot, ns.
    pub since_boot_ns: i64,
    /// Physical acceleration with gravity removed, m/s², device frame.
    pub acceleration_mps2: [f64; 3],
    /// Rotation rate, rad/s, device frame.
    pub rotation_rate_radps: [f64; 3],
}

/// A sample stamped on the phone's UTC estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSample {
    /// UTC ns.
    pub utc_ns: i64,
    /// m/s², physical sign.
    pub acceleration_mps2: [f64; 3],
    /// rad/s.
    pub rotation_rate_radps: [f64; 3],
}

/// Seconds (float) to ns, rounded to the nearest ns, ties to even (numpy's `rint`).
pub fn seconds_to_ns(seconds: f64) -> i64 {
    (seconds * 1e9).round_ties_even() as i64
}

/// Core Motion `userAcceleration` (g) to physical acceleration (m/s²): the sign flips.
pub fn core_motion_user_acceleration_to_mps2(user_acceleration_g: [f64; 3]) -> [f64; 3] {
    user_acceleration_g.map(|g| -STANDARD_GRAVITY_MPS2 * g)
}

/// A CMDeviceMotion-like sample as the app gets it from Core Motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoreMotionSample {
    /// `CMLogItem.timestamp`, s since boot.
    pub seconds_since_boot: f64,
    /// `userAcceleration`, g, Core Motion's sign (negative physical).
    pub user_acceleration_g: [f64; 3],
    /// `rotationRate`, rad/s.
    pub rotation_rate_radps: [f64; 3],
}

/// An Android-like sample: `TYPE_LINEAR_ACCELERATION` and `TYPE_GYROSCOPE` at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AndroidSample {
    /// `SensorEvent.timestamp`, ns on the elapsedRealtimeNanos base.
    pub elapsed_realtime_ns: i64,
    /// m/s², physical sign.
    pub linear_acceleration_mps2: [f64; 3],
    /// rad/s.
    pub gyroscope_radps: [f64; 3],
}

impl CoreMotionSample {
    /// SI units and physical sign. A non-finite time becomes 0 ns with NaN acceleration, which the checks
    /// reject as non-finite (the Python pipeline does the same: a NaN time cannot become an integer).
    pub fn to_raw(&self) -> RawSample {
        let finite = self.seconds_since_boot.is_finite();
        RawSample {
            since_boot_ns: if finite { seconds_to_ns(self.seconds_since_boot) } else { 0 },
            acceleration_mps2: if finite {
                core_motion_user_acceleration_to_mps2(self.user_acceleration_g)
            } else {
                [f64::NAN; 3]
            },
            rotation_rate_radps: self.rotation_rate_radps,
        }
    }
}

impl AndroidSample {
    /// SI units and physical sign already: only the field names change.
    pub fn to_raw(&self) -> RawSample {
        RawSample {
            since_boot_ns: self.elapsed_realtime_ns,
            acceleration_mps2: self.linear_acceleration_mps2,
            rotation_rate_radps: self.gyroscope_radps,
        }
    }
}
