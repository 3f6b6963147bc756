// The Swift face of the phone core's C ABI (phone_core/include/rendezvous_phone_core.h), mirroring the Kotlin
// binding (phone_core/kotlin): RideKey, SenderOptions, PhoneSender with match and show callbacks.
// Written against the header; never compiled or run (README.md).

import CRendezvousPhoneCore
import Foundation

/// A call into the phone core failed; `message` is the core's one-line reason.
public struct PhoneCoreError: Error, CustomStringConvertible {
    public let message: String
    public var description: String { message }
}

/// The vehicle's decision for one window (`rendezvous.v1.Decision`).
public enum Decision: Int32 {
    case unspecified = 0, match, uncertain, insufficientMotion, notVisible
}

/// One verified result of the vehicle for this phone's grant: signed by the granted vehicle, for this ride and
/// grant, fresher than the last one delivered. Times are UTC ns.
public struct MatchNotice {
    public let decision: Decision
    public let trackId: Int64
    /// Probability in [0, 1] that `trackId` is the rider.
    public let confidence: Float
    public let windowStartUtcNs: Int64
    public let windowEndUtcNs: Int64
    public let sequence: UInt64
}

/// The motion the vehicle asks for on each beat (`rendezvous.v1.GestureKind`).
public enum Gesture: Int32 {
    case unspecified = 0, raise, shake
}

/// The vehicle asks the rider to move the phone to a beat: show `text`, pulse haptics and the screen at each of
/// `beatUtcNs` (the phone's UTC clock, ns). Verified by the core: signed by the granted vehicle, for this ride and
/// grant, fresh, at most one per 10 s. `nonce` is the request's 16 fresh bytes (prompted once).
public struct ShowPrompt {
    public let text: String
    public let gesture: Gesture
    public let beatUtcNs: [Int64]
    public let startUtcNs: Int64
    public let deadlineUtcNs: Int64
    public let nonce: [UInt8]
    public let sequence: UInt64
    public let shownUtcNs: Int64
}

/// Why a show request was not prompted (`phone_sdk.show.ShowRejectReason`); the raw value is the core's counter.
public enum ShowRejection: String, CaseIterable {
    case forged = "show_forged"
    case malformed = "show_malformed"
    case otherRide = "show_other_ride"
    case replayed = "show_replayed"
    case stale = "show_stale"
    case tooEarly = "show_too_early"
    case tooFrequent = "show_too_frequent"
    case revoked = "show_revoked"
}

/// What the sender did so far.
public struct SenderStats {
    public let batchesSent: UInt64
    public let payloadBytesSent: UInt64
    public let clockReplies: UInt64
    public let matchesDelivered: UInt64
    public let matchesRefused: UInt64
    public let promptsShown: UInt64
    public let showRequestsRefused: UInt64
}

/// The rider's Ed25519 ride key: a fresh one every ride; the booking signs a ticket for `publicText`.
public struct RideKey {
    let privateBytes: [UInt8]
    public let publicBytes: [UInt8]

    /// The public key as unpadded base64url, as the booking expects it.
    public var publicText: String {
        Data(publicBytes).base64EncodedString()
            .replacingOccurrences(of: "+", with: "-")
            .replacingOccurrences(of: "/", with: "_")
            .replacingOccurrences(of: "=", with: "")
    }

    public static func generate() throws -> RideKey {
        var privateBytes = [UInt8](repeating: 0, count: 32)
        var publicBytes = [UInt8](repeating: 0, count: 32)
        guard rdzv_ride_key_generate(&privateBytes, &publicBytes) == 0 else {
            throw PhoneCoreError(message: "the phone core made no key")
        }
        return RideKey(privateBytes: privateBytes, publicBytes: publicBytes)
    }
}

/// How a `PhoneSender` connects and what it grants: the ride, the vehicle's `rdzv-vehicle-v1:` key, the ride key
/// and its booking ticket (`rdzv-ticket-v1:`), Zenoh `mode` ("peer" or "client") with explicit endpoints (no
/// multicast scouting on phones), and the grant's validity in minutes (at most 30).
public struct SenderOptions {
    public var rideId: String
    public var vehicleKey: String
    public var rideKey: RideKey
    public var ticket: String
    public var mode: String
    public var connect: String?
    public var listen: String?
    public var validityMinutes: Double

    public init(rideId: String, vehicleKey: String, rideKey: RideKey, ticket: String, mode: String = "peer",
                connect: String? = nil, listen: String? = nil, validityMinutes: Double = 10.0) {
        self.rideId = rideId
        self.vehicleKey = vehicleKey
        self.rideKey = rideKey
        self.ticket = ticket
        self.mode = mode
        self.connect = connect
        self.listen = listen
        self.validityMinutes = validityMinutes
    }
}

private let errorBytes = 512

/// The app's closures, handed to the core as the callbacks' context (retained until the sender is closed).
private final class Listeners {
    let onMatch: (MatchNotice) -> Void
    let onShow: ((ShowPrompt) -> Void)?

    init(onMatch: @escaping (MatchNotice) -> Void, onShow: ((ShowPrompt) -> Void)?) {
        self.onMatch = onMatch
        self.onShow = onShow
    }
}

private let matchTrampoline: RdzvMatchCallback = { context, match in
    guard let context, let match else { return }
    let raw = match.pointee
    let notice = MatchNotice(
        decision: Decision(rawValue: raw.decision) ?? .unspecified, trackId: raw.track_id, confidence: raw.confidence,
        windowStartUtcNs: raw.window_start_utc_ns, windowEndUtcNs: raw.window_end_utc_ns, sequence: raw.sequence)
    Unmanaged<Listeners>.fromOpaque(context).takeUnretainedValue().onMatch(notice)
}

private let showTrampoline: RdzvShowCallback = { context, prompt in
    guard let context, let prompt, let onShow = Unmanaged<Listeners>.fromOpaque(context).takeUnretainedValue().onShow
    else { return }
    let raw = prompt.pointee
    let count = min(Int(raw.beat_count), Int(RDZV_MAX_SHOW_BEATS))
    let beats = withUnsafeBytes(of: raw.beat_utc_ns) { buffer in
        (0..<count).map { buffer.load(fromByteOffset: $0 * MemoryLayout<Int64>.stride, as: Int64.self) }
    }
    onShow(ShowPrompt(
        text: raw.text.map { String(cString: $0) } ?? "", gesture: Gesture(rawValue: raw.gesture) ?? .unspecified,
        beatUtcNs: beats, startUtcNs: raw.start_utc_ns, deadlineUtcNs: raw.deadline_utc_ns,
        nonce: withUnsafeBytes(of: raw.nonce) { Array($0) }, sequence: raw.sequence, shownUtcNs: raw.shown_utc_ns))
}

private func withOptionalCString<R>(_ text: String?, _ body: (UnsafePointer<CChar>?) -> R) -> R {
    guard let text else { return body(nil) }
    return text.withCString { body($0) }
}

private func withOptionalBuffer<R>(_ values: [Int64]?, _ body: (UnsafePointer<Int64>?) -> R) -> R {
    guard let values else { return body(nil) }
    return values.withUnsafeBufferPointer { body($0.baseAddress) }
}

/// The NUL-terminated text in `buffer`.
private func cString(_ buffer: [CChar]) -> String {
    buffer.withUnsafeBufferPointer { String(cString: $0.baseAddress!) }
}

/// The rider's phone on Zenoh through the Rust phone core:
/// `let sender = try PhoneSender.start(options, onShow: { prompt in ... }) { notice in ... }`, then `push`, then `close()`.
///
/// Use a sender from one thread (the motion handler's queue); `onMatch` and `onShow` run on a Zenoh thread
/// (return quickly; hop to the main queue for UI).
public final class PhoneSender {
    private var handle: OpaquePointer?
    private let listeners: Unmanaged<Listeners>

    private init(handle: OpaquePointer, listeners: Unmanaged<Listeners>) {
        self.handle = handle
        self.listeners = listeners
    }

    /// Sign a grant valid from now and start streaming; throws `PhoneCoreError` if the core refuses. `onMatch`
    /// hears the vehicle's verified results, `onShow` (when given) its verified show requests.
    public static func start(_ options: SenderOptions, onShow: ((ShowPrompt) -> Void)? = nil,
                             onMatch: @escaping (MatchNotice) -> Void) throws -> PhoneSender {
        let listeners = Unmanaged.passRetained(Listeners(onMatch: onMatch, onShow: onShow))
        var error = [CChar](repeating: 0, count: errorBytes)
        let handle = options.rideKey.privateBytes.withUnsafeBufferPointer { rideKey in
            withOptionalCString(options.connect) { connect in
                withOptionalCString(options.listen) { listen in
                    rdzv_sender_start(
                        options.rideId, options.vehicleKey, rideKey.baseAddress, options.ticket, options.mode, connect,
                        listen, options.validityMinutes, matchTrampoline, onShow == nil ? nil : showTrampoline,
                        listeners.toOpaque(), &error, errorBytes)
                }
            }
        }
        guard let handle else {
            listeners.release()
            throw PhoneCoreError(message: cString(error))
        }
        return PhoneSender(handle: handle, listeners: listeners)
    }

    deinit {
        try? close()
    }

    private func open() throws -> OpaquePointer {
        guard let handle else { throw PhoneCoreError(message: "the PhoneSender is closed") }
        return handle
    }

    private func checked(_ result: Int32, _ error: [CChar]) throws -> Int {
        guard result >= 0 else { throw PhoneCoreError(message: cString(error)) }
        return Int(result)
    }

    /// Push Core Motion samples: `secondsSinceBoot` (CMLogItem.timestamp, s), `userAccelerationG` (g, Core
    /// Motion's sign, x0 y0 z0 x1 ...), `rotationRateRadps` (rad/s, interleaved), `receivedUtcNs` (wall clock at
    /// delivery, UTC ns) or nil for now. Returns the number of batches sent.
    @discardableResult
    public func pushCoreMotion(secondsSinceBoot: [Double], userAccelerationG: [Double], rotationRateRadps: [Double],
                               receivedUtcNs: [Int64]? = nil) throws -> Int {
        let count = secondsSinceBoot.count
        precondition(userAccelerationG.count == 3 * count && rotationRateRadps.count == 3 * count, "vectors are [count * 3]")
        precondition(receivedUtcNs == nil || receivedUtcNs?.count == count, "one receipt time per sample")
        let sender = try open()
        var error = [CChar](repeating: 0, count: errorBytes)
        let sent = withOptionalBuffer(receivedUtcNs) { received in
            rdzv_sender_push_core_motion(sender, count, secondsSinceBoot, userAccelerationG, rotationRateRadps, received,
                                         &error, errorBytes)
        }
        return try checked(sent, error)
    }

    /// Wait up to `timeoutS` seconds for a vehicle to subscribe; true if one did.
    public func waitForSubscriber(timeoutS: Double) throws -> Bool {
        let sender = try open()
        return rdzv_sender_wait_for_subscriber(sender, timeoutS) == 1
    }

    /// The grant id, 32 lowercase hex characters (the last chunk of this grant's keys).
    public func grantId() throws -> String {
        let sender = try open()
        var out = [CChar](repeating: 0, count: 33)
        guard rdzv_sender_grant_id(sender, &out, 33) == 0 else { throw PhoneCoreError(message: "no grant id") }
        return cString(out)
    }

    public func stats() throws -> SenderStats {
        let sender = try open()
        var raw = RdzvStats()
        guard rdzv_sender_stats(sender, &raw) == 0 else { throw PhoneCoreError(message: "no stats") }
        return SenderStats(
            batchesSent: raw.batches_sent, payloadBytesSent: raw.payload_bytes_sent, clockReplies: raw.clock_replies,
            matchesDelivered: raw.matches_delivered, matchesRefused: raw.matches_refused,
            promptsShown: raw.prompts_shown, showRequestsRefused: raw.show_requests_refused)
    }

    /// How many times the core refused something for `reason` (its counter name: `match_stale`, `non_finite`, ...).
    public func rejections(_ reason: String) throws -> Int64 {
        let sender = try open()
        let count = rdzv_sender_rejection_count(sender, reason)
        guard count >= 0 else { throw PhoneCoreError(message: "the phone core could not count \(reason)") }
        return count
    }

    /// The show requests refused so far, by reason (only the reasons counted at least once).
    public func showRejections() throws -> [ShowRejection: Int64] {
        var counts: [ShowRejection: Int64] = [:]
        for rejection in ShowRejection.allCases {
            let count = try rejections(rejection.rawValue)
            if count > 0 { counts[rejection] = count }
        }
        return counts
    }

    /// Withdraw the grant: the vehicle deletes what it holds; nothing more is sent.
    public func revoke() throws {
        let sender = try open()
        var error = [CChar](repeating: 0, count: errorBytes)
        _ = try checked(rdzv_sender_revoke(sender, &error, errorBytes), error)
    }

    /// Send the pending partial batch and close the session (idempotent); no callback runs after it returns.
    public func close() throws {
        guard let current = handle else { return }
        handle = nil
        var error = [CChar](repeating: 0, count: errorBytes)
        let result = rdzv_sender_close(current, &error, errorBytes)
        listeners.release()
        _ = try checked(result, error)
    }
}
