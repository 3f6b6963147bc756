package rendezvous.phonecore

import com.sun.jna.Callback
import com.sun.jna.Library
import com.sun.jna.Native
import com.sun.jna.Pointer
import com.sun.jna.Structure

/** The C ABI of include/rendezvous_phone_core.h, as JNA sees it (size_t is 64-bit: 64-bit platforms only). */
internal interface NativeCore : Library {
    fun rdzv_ride_key_generate(outPrivate: ByteArray, outPublic: ByteArray): Int

    fun rdzv_sender_start(
        rideId: String, vehicleKey: String, rideKey: ByteArray, ticket: String, mode: String?, connect: String?,
        listen: String?, validityMinutes: Double, onMatch: MatchCallback?, onShow: ShowCallback?, context: Pointer?,
        error: ByteArray, errorLen: Long,
    ): Pointer?

    fun rdzv_sender_push_core_motion(
        sender: Pointer, count: Long, secondsSinceBoot: DoubleArray, userAccelerationG: DoubleArray,
        rotationRateRadps: DoubleArray, receivedUtcNs: LongArray?, error: ByteArray, errorLen: Long,
    ): Int

    fun rdzv_sender_push_android(
        sender: Pointer, count: Long, elapsedRealtimeNs: LongArray, linearAccelerationMps2: DoubleArray,
        gyroscopeRadps: DoubleArray, receivedUtcNs: LongArray?, error: ByteArray, errorLen: Long,
    ): Int

    fun rdzv_sender_wait_for_subscriber(sender: Pointer, timeoutS: Double): Int
    fun rdzv_sender_grant_id(sender: Pointer, out: ByteArray, outLen: Long): Int
    fun rdzv_sender_stats(sender: Pointer, out: RdzvStats): Int
    fun rdzv_sender_rejection_count(sender: Pointer, reason: String): Long
    fun rdzv_sender_revoke(sender: Pointer, error: ByteArray, errorLen: Long): Int
    fun rdzv_sender_close(sender: Pointer, error: ByteArray, errorLen: Long): Int

    /** `void (*)(void *context, const RdzvMatch *match)`, called on a Zenoh thread. */
    fun interface MatchCallback : Callback {
        fun invoke(context: Pointer?, match: Pointer)
    }

    /** `void (*)(void *context, const RdzvShowPrompt *prompt)`, called on a Zenoh thread. */
    fun interface ShowCallback : Callback {
        fun invoke(context: Pointer?, prompt: Pointer)
    }

    companion object {
        val library: NativeCore by lazy { Native.load("rendezvous_phone_core", NativeCore::class.java) }
    }
}

@Structure.FieldOrder("decision", "trackId", "confidence", "windowStartUtcNs", "windowEndUtcNs", "sequence")
internal class RdzvMatch(pointer: Pointer) : Structure(pointer) {
    @JvmField var decision: Int = 0
    @JvmField var trackId: Long = 0
    @JvmField var confidence: Float = 0f
    @JvmField var windowStartUtcNs: Long = 0
    @JvmField var windowEndUtcNs: Long = 0
    @JvmField var sequence: Long = 0

    init {
        read()
    }
}

/** `RDZV_MAX_SHOW_BEATS`: the beats a show prompt can carry. */
internal const val MAX_SHOW_BEATS = 8

@Structure.FieldOrder(
    "gesture", "text", "beatCount", "beatUtcNs", "startUtcNs", "deadlineUtcNs", "nonce", "sequence", "shownUtcNs",
)
internal class RdzvShowPrompt(pointer: Pointer) : Structure(pointer) {
    @JvmField var gesture: Int = 0
    @JvmField var text: String? = null
    @JvmField var beatCount: Int = 0
    @JvmField var beatUtcNs: LongArray = LongArray(MAX_SHOW_BEATS)
    @JvmField var startUtcNs: Long = 0
    @JvmField var deadlineUtcNs: Long = 0
    @JvmField var nonce: ByteArray = ByteArray(16)
    @JvmField var sequence: Long = 0
    @JvmField var shownUtcNs: Long = 0

    init {
        read()
    }
}

@Structure.FieldOrder(
    "batchesSent", "payloadBytesSent", "clockReplies", "matchesDelivered", "matchesRefused", "promptsShown",
    "showRequestsRefused",
)
internal class RdzvStats : Structure() {
    @JvmField var batchesSent: Long = 0
    @JvmField var payloadBytesSent: Long = 0
    @JvmField var clockReplies: Long = 0
    @JvmField var matchesDelivered: Long = 0
    @JvmField var matchesRefused: Long = 0
    @JvmField var promptsShown: Long = 0
    @JvmField var showRequestsRefused: Long = 0
}
