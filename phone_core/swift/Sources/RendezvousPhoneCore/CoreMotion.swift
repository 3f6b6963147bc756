// Core Motion in: CMDeviceMotion updates pushed as the core takes them. Only where Core Motion exists (iOS).
// Written against the header; never compiled or run (README.md).

#if canImport(CoreMotion)
import CoreMotion

extension PhoneSender {
    /// Push `CMDeviceMotion` updates as `CMMotionManager` delivers them: `timestamp`, `userAcceleration` (g, Core
    /// Motion's sign: the core flips it) and `rotationRate` (rad/s); `receivedUtcNs` the wall clock at delivery
    /// (one per motion) or nil for now. Returns the number of batches sent.
    @discardableResult
    public func push(_ motions: [CMDeviceMotion], receivedUtcNs: [Int64]? = nil) throws -> Int {
        try pushCoreMotion(
            secondsSinceBoot: motions.map(\.timestamp),
            userAccelerationG: motions.flatMap { [$0.userAcceleration.x, $0.userAcceleration.y, $0.userAcceleration.z] },
            rotationRateRadps: motions.flatMap { [$0.rotationRate.x, $0.rotationRate.y, $0.rotationRate.z] },
            receivedUtcNs: receivedUtcNs)
    }
}
#endif
