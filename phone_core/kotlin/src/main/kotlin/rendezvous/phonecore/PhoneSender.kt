package rendezvous.phonecore

import com.sun.jna.Pointer
import java.util.Base64

/** A call into the phone core failed; the message is the core's one-line reason. */
class PhoneCoreException(message: String) : RuntimeException(message)

/** The vehicle's decision for one window (rendezvous.v1.Decision). */
enum class Decision { UNSPECIFIED, MATCH, UNCERTAIN, INSUFFICIENT_MOTION, NOT_VISIBLE }

/**
 * One verified result of the vehicle for this phone's grant: signed by the granted vehicle, for this ride and
 * grant, fresher than the last one delivered. Times are UTC ns.
 */
data class MatchNotice(
    val decision: Decision,
    val trackId: Long,
    val confidence: Float,
    val windowStartUtcNs: Long,
    val windowEndUtcNs: Long,
    val sequence: Long,
)

/** The motion the vehicle asks for on each beat (rendezvous.v1.GestureKind). */
enum class Gesture { UNSPECIFIED, RAISE, SHAKE }

/**
 * The vehicle asks the rider to move the phone to a beat (it cannot tell a still rider from other still people):
 * show [text], pulse haptics and the screen at each of [beatUtcNs] (the phone's UTC clock, ns). Verified by the
 * core: signed by the granted vehicle, for this ride and grant, fresh, at most one per 10 s. [nonceHex] is the
 * request's 16 fresh bytes, prompted once; [sequence] increases strictly per grant; times are UTC ns.
 */
data class ShowPrompt(
    val text: String,
    val gesture: Gesture,
    val beatUtcNs: List<Long>,
    val startUtcNs: Long,
    val deadlineUtcNs: Long,
    val nonceHex: String,
    val sequence: Long,
    val shownUtcNs: Long,
)

/** Hears the vehicle's show requests; called on a Zenoh thread (return quickly). */
fun interface ShowListener {
    fun onShow(prompt: ShowPrompt)
}

/** Why a show request was not prompted (`phone_sdk.show.ShowRejectReason`); [counter] is the core's counter name. */
enum class ShowRejection(val counter: String) {
    FORGED("show_forged"),
    MALFORMED("show_malformed"),
    OTHER_RIDE("show_other_ride"),
    REPLAYED("show_replayed"),
    STALE("show_stale"),
    TOO_EARLY("show_too_early"),
    TOO_FREQUENT("show_too_frequent"),
    REVOKED("show_revoked"),
}

/** What the sender did so far. */
data class SenderStats(
    val batchesSent: Long,
    val payloadBytesSent: Long,
    val clockReplies: Long,
    val matchesDelivered: Long,
    val matchesRefused: Long,
    val promptsShown: Long,
    val showRequestsRefused: Long,
)

/** The rider's Ed25519 ride key: a fresh one every ride; the booking signs a ticket for [publicText]. */
class RideKey private constructor(internal val privateBytes: ByteArray, val publicBytes: ByteArray) {
    /** The public key as unpadded base64url, as the booking expects it. */
    val publicText: String get() = Base64.getUrlEncoder().withoutPadding().encodeToString(publicBytes)

    companion object {
        fun generate(): RideKey {
            val private = ByteArray(32)
            val public = ByteArray(32)
            check(NativeCore.library.rdzv_ride_key_generate(private, public) == 0) { "the phone core made no key" }
            return RideKey(private, public)
        }
    }
}

/**
 * How a [PhoneSender] connects and what it grants: the ride, the vehicle's `rdzv-vehicle-v1:` key, the ride key
 * and its booking ticket (`rdzv-ticket-v1:`), Zenoh `mode` ("peer" or "client") with explicit endpoints (no
 * multicast scouting on phones), and the grant's validity in minutes (at most 30).
 */
data class SenderOptions(
    val rideId: String,
    val vehicleKey: String,
    val rideKey: RideKey,
    val ticket: String,
    val mode: String = "peer",
    val connect: String? = null,
    val listen: String? = null,
    val validityMinutes: Double = 10.0,
)

private const val ERROR_BYTES = 512L

private fun ByteArray.cString(): String = String(this, 0, indexOf(0).let { if (it < 0) size else it }, Charsets.UTF_8)

private fun showPrompt(raw: RdzvShowPrompt) = ShowPrompt(
    raw.text.orEmpty(),
    Gesture.entries.getOrElse(raw.gesture) { Gesture.UNSPECIFIED },
    raw.beatUtcNs.take(raw.beatCount.coerceIn(0, MAX_SHOW_BEATS)),
    raw.startUtcNs,
    raw.deadlineUtcNs,
    raw.nonce.joinToString("") { "%02x".format(it) },
    raw.sequence,
    raw.shownUtcNs,
)

/**
 * The rider's phone on Zenoh through the Rust phone core:
 * `PhoneSender.start(options, onShow = { prompt -> ... }) { notice -> ... }.use { ... }`.
 *
 * Push samples from one thread; `onMatch` and `onShow` run on a Zenoh thread (return quickly).
 */
class PhoneSender private constructor(
    private var handle: Pointer?,
    private val matchCallback: NativeCore.MatchCallback,
    private val showCallback: NativeCore.ShowCallback?,
) : AutoCloseable {
    companion object {
        /**
         * Sign a grant valid from now and start streaming; [PhoneCoreException] if the core refuses. [onMatch] hears
         * the vehicle's verified results, [onShow] (when given) its verified show requests.
         */
        fun start(options: SenderOptions, onShow: ShowListener? = null, onMatch: (MatchNotice) -> Unit): PhoneSender {
            val matchCallback = NativeCore.MatchCallback { _, pointer ->
                val raw = RdzvMatch(pointer)
                onMatch(
                    MatchNotice(
                        Decision.entries.getOrElse(raw.decision) { Decision.UNSPECIFIED }, raw.trackId, raw.confidence,
                        raw.windowStartUtcNs, raw.windowEndUtcNs, raw.sequence,
                    ),
                )
            }
            val showCallback = onShow?.let { listener ->
                NativeCore.ShowCallback { _, pointer -> listener.onShow(showPrompt(RdzvShowPrompt(pointer))) }
            }
            val error = ByteArray(ERROR_BYTES.toInt())
            val handle = NativeCore.library.rdzv_sender_start(
                options.rideId, options.vehicleKey, options.rideKey.privateBytes, options.ticket, options.mode,
                options.connect, options.listen, options.validityMinutes, matchCallback, showCallback, null, error, ERROR_BYTES,
            ) ?: throw PhoneCoreException(error.cString())
            // The callback objects are kept by the sender: JNA must not let them be collected while Zenoh may call them.
            return PhoneSender(handle, matchCallback, showCallback)
        }
    }

    private fun open(): Pointer = handle ?: throw IllegalStateException("the PhoneSender is closed")

    private fun checked(result: Int, error: ByteArray): Int {
        if (result < 0) throw PhoneCoreException(error.cString())
        return result
    }

    /**
     * Push Core Motion samples: [secondsSinceBoot] (CMLogItem.timestamp, s), [userAccelerationG] (g, Core Motion's
     * sign, x0 y0 z0 x1 ...), [rotationRateRadps] (rad/s, interleaved), [receivedUtcNs] (wall clock at delivery,
     * UTC ns) or null for now. Returns the number of batches sent.
     */
    fun pushCoreMotion(
        secondsSinceBoot: DoubleArray, userAccelerationG: DoubleArray, rotationRateRadps: DoubleArray, receivedUtcNs: LongArray? = null,
    ): Int {
        val count = secondsSinceBoot.size
        require(userAccelerationG.size == 3 * count && rotationRateRadps.size == 3 * count) { "vectors are [count * 3]" }
        require(receivedUtcNs == null || receivedUtcNs.size == count) { "one receipt time per sample" }
        val error = ByteArray(ERROR_BYTES.toInt())
        return checked(
            NativeCore.library.rdzv_sender_push_core_motion(
                open(), count.toLong(), secondsSinceBoot, userAccelerationG, rotationRateRadps, receivedUtcNs, error, ERROR_BYTES,
            ),
            error,
        )
    }

    /**
     * Push Android samples: [elapsedRealtimeNs] (SensorEvent.timestamp), [linearAccelerationMps2]
     * (TYPE_LINEAR_ACCELERATION, m/s², interleaved), [gyroscopeRadps] (rad/s, interleaved), [receivedUtcNs] or null.
     */
    fun pushAndroid(
        elapsedRealtimeNs: LongArray, linearAccelerationMps2: DoubleArray, gyroscopeRadps: DoubleArray, receivedUtcNs: LongArray? = null,
    ): Int {
        val count = elapsedRealtimeNs.size
        require(linearAccelerationMps2.size == 3 * count && gyroscopeRadps.size == 3 * count) { "vectors are [count * 3]" }
        require(receivedUtcNs == null || receivedUtcNs.size == count) { "one receipt time per sample" }
        val error = ByteArray(ERROR_BYTES.toInt())
        return checked(
            NativeCore.library.rdzv_sender_push_android(
                open(), count.toLong(), elapsedRealtimeNs, linearAccelerationMps2, gyroscopeRadps, receivedUtcNs, error, ERROR_BYTES,
            ),
            error,
        )
    }

    /** Wait up to [timeoutS] seconds for a vehicle to subscribe; true if one did. */
    fun waitForSubscriber(timeoutS: Double): Boolean = NativeCore.library.rdzv_sender_wait_for_subscriber(open(), timeoutS) == 1

    /** The grant id, 32 lowercase hex characters (the last chunk of this grant's keys). */
    val grantId: String
        get() {
            val out = ByteArray(33)
            check(NativeCore.library.rdzv_sender_grant_id(open(), out, out.size.toLong()) == 0)
            return out.cString()
        }

    fun stats(): SenderStats {
        val raw = RdzvStats()
        check(NativeCore.library.rdzv_sender_stats(open(), raw) == 0)
        raw.read()
        return SenderStats(
            raw.batchesSent, raw.payloadBytesSent, raw.clockReplies, raw.matchesDelivered, raw.matchesRefused, raw.promptsShown,
            raw.showRequestsRefused,
        )
    }

    /** How many times the core refused something for [reason] (its counter name: `match_stale`, `non_finite`, ...). */
    fun rejections(reason: String): Long {
        val count = NativeCore.library.rdzv_sender_rejection_count(open(), reason)
        check(count >= 0) { "the phone core could not count $reason" }
        return count
    }

    /** The show requests refused so far, by reason (only the reasons counted at least once). */
    fun showRejections(): Map<ShowRejection, Long> =
        ShowRejection.entries.associateWith { rejections(it.counter) }.filterValues { it > 0 }

    /** Withdraw the grant: the vehicle deletes what it holds; nothing more is sent. */
    fun revoke() {
        val error = ByteArray(ERROR_BYTES.toInt())
        checked(NativeCore.library.rdzv_sender_revoke(open(), error, ERROR_BYTES), error)
    }

    /** Send the pending partial batch and close the session (idempotent). */
    override fun close() {
        val current = handle ?: return
        handle = null
        val error = ByteArray(ERROR_BYTES.toInt())
        checked(NativeCore.library.rdzv_sender_close(current, error, ERROR_BYTES), error)
        java.lang.ref.Reference.reachabilityFence(matchCallback)
        java.lang.ref.Reference.reachabilityFence(showCallback)
    }
}
