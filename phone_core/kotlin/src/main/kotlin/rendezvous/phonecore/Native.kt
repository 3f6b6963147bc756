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
        listen: String?, validityMinutes: Double, onMatch: MatchCallback?, context: Pointer?, error: ByteArray, errorLen: Long,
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
    fun rdzv_sender_revoke(sender: Pointer, error: ByteArray, errorLen: Long): Int
    fun rdzv_sender_close(sender: Pointer, error: ByteArray, errorLen: Long): Int

    /** `void (*)(void *context, const RdzvMatch *match)`, called on a Zenoh thread. */
    fun interface MatchCallback : Callback {
        fun invoke(context: Pointer?, match: Pointer)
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

@Structure.FieldOrder("batchesSent", "payloadBytesSent", "clockReplies", "matchesDelivered", "matchesRefused")
internal class RdzvStats : Structure() {
    @JvmField var batchesSent: Long = 0
    @JvmField var payloadBytesSent: Long = 0
    @JvmField var clockReplies: Long = 0
    @JvmField var matchesDelivered: Long = 0
    @JvmField var matchesRefused: Long = 0
}
