package rendezvous.phonecore

import java.io.BufferedReader
import java.io.File
import java.net.ServerSocket
import java.nio.file.Files
import java.util.concurrent.CountDownLatch
import java.util.concurrent.TimeUnit
import java.util.concurrent.atomic.AtomicReference
import kotlin.math.sin
import org.junit.jupiter.api.Assertions.assertEquals
import org.junit.jupiter.api.Assertions.assertTrue
import org.junit.jupiter.api.Test
import org.junit.jupiter.api.assertThrows

/**
 * The Kotlin binding against the Python vehicle (`tests/phone_core/vehicle.py`, a `vehicle_sdk.VehicleReceiver`):
 * a sender is created, pushes samples, and receives the vehicle's signed match result and show request through its
 * callbacks; a second show request within 10 s is refused and counted.
 */
class PhoneSenderTest {
    private val repo = File(System.getProperty("rendezvous.repo")).canonicalFile
    private val python = System.getProperty("rendezvous.python")
    private val ride = "ride-kotlin-1"
    private val vehicleId = "vehicle-kotlin"

    private fun run(vararg command: String): String {
        val process = ProcessBuilder(python, *command).directory(repo).redirectErrorStream(true).start()
        val out = process.inputStream.bufferedReader().readText()
        check(process.waitFor(60, TimeUnit.SECONDS) && process.exitValue() == 0) { "${command.joinToString(" ")} failed: $out" }
        return out
    }

    private fun firstWordStarting(text: String, prefix: String) = text.split(Regex("\\s+")).first { it.startsWith(prefix) }

    private fun BufferedReader.waitForLine(timeoutS: Long, predicate: (String) -> Boolean): String {
        val found = AtomicReference<String>()
        val reader = Thread {
            while (true) {
                val line = readLine() ?: break
                if (predicate(line)) {
                    found.set(line)
                    break
                }
            }
        }.apply { isDaemon = true; start() }
        reader.join(TimeUnit.SECONDS.toMillis(timeoutS))
        return found.get() ?: error("no such line within $timeoutS s")
    }

    @Test
    fun `a ride key is 32 private and 32 public bytes and keys differ`() {
        val first = RideKey.generate()
        assertEquals(32, first.publicBytes.size)
        assertEquals(43, first.publicText.length)
        assertTrue(!first.publicBytes.contentEquals(RideKey.generate().publicBytes))
    }

    @Test
    fun `a sender without a valid vehicle key is refused with the core's reason`() {
        val error = assertThrows<PhoneCoreException> {
            PhoneSender.start(SenderOptions(ride, "rdzv-vehicle-v1:nonsense", RideKey.generate(), "rdzv-ticket-v1:AA")) {}
        }
        assertTrue(error.message!!.startsWith("vehicle key"), error.message)
    }

    @Test
    fun `the sender streams to the Python vehicle and gets its signed match result and show request`() {
        val dir = Files.createTempDirectory("phone-core-kotlin").toFile()
        val vehicleKey = firstWordStarting(
            run("-m", "vehicle_sdk", "keygen", "--vehicle-id", vehicleId, "--out", "$dir/vehicle.key"), "rdzv-vehicle-v1:",
        )
        val bookingKey = firstWordStarting(
            run("-m", "shared_proto.booking", "keygen", "--booking-id", "kotlin-booking", "--out", "$dir/booking.key"), "rdzv-booking-v1:",
        )
        val rideKey = RideKey.generate()
        val ticket = firstWordStarting(
            run("-m", "shared_proto.booking", "ticket", "--key", "$dir/booking.key", "--ride", ride,
                "--rider-public-key=${rideKey.publicText}", "--vehicle-id", vehicleId),
            "rdzv-ticket-v1:",
        )
        val port = ServerSocket(0).use { it.localPort }
        val endpoint = "tcp/127.0.0.1:$port"
        val vehicle = ProcessBuilder(python, "tests/phone_core/vehicle.py", "--keys", "$dir/vehicle.key", "--booking-key", bookingKey,
            "--ride", ride, "--listen", endpoint).directory(repo).redirectError(ProcessBuilder.Redirect.INHERIT).start()
        val vehicleOut = vehicle.inputStream.bufferedReader()
        val vehicleIn = vehicle.outputStream.bufferedWriter()
        try {
            val delivered = CountDownLatch(1)
            val notice = AtomicReference<MatchNotice>()
            val shown = CountDownLatch(1)
            val prompt = AtomicReference<ShowPrompt>()
            val onShow = ShowListener {
                prompt.set(it)
                shown.countDown()
            }
            PhoneSender.start(SenderOptions(ride, vehicleKey, rideKey, ticket, connect = endpoint), onShow) {
                notice.set(it)
                delivered.countDown()
            }.use { sender ->
                assertTrue(sender.waitForSubscriber(15.0), "the vehicle subscribed")
                // 3 s of a phone swinging gently, pushed in real time as Core Motion delivers it.
                for (chunk in 0 until 30) {
                    val seconds = DoubleArray(10) { 100.0 + (chunk * 10 + it) * 0.01 }
                    val user = DoubleArray(30) { if (it % 3 == 0) 0.05 * sin(seconds[it / 3] * 6.0) else 0.0 }
                    val rotation = DoubleArray(30) { if (it % 3 == 2) 0.2 else 0.0 }
                    sender.pushCoreMotion(seconds, user, rotation)
                    Thread.sleep(100)
                }
                vehicleOut.waitForLine(20) { it.contains("\"${sender.grantId}\": ") && !it.contains("\"${sender.grantId}\": 0") }
                vehicleIn.write("result\n")
                vehicleIn.flush()
                assertTrue(delivered.await(20, TimeUnit.SECONDS), "the match callback was called")
                val stats = sender.stats()
                assertEquals(Decision.MATCH, notice.get().decision)
                assertEquals(3L, notice.get().trackId)
                assertEquals(1L, stats.matchesDelivered)
                // 300 samples in 40-sample batches (shared_proto.batch.BATCH_SAMPLES): 7 or 8, the last one still filling.
                assertTrue(stats.batchesSent >= 6, "batches sent: ${stats.batchesSent}")

                // The vehicle asks for a 3-beat raise (tests/phone_core/vehicle.py "show"); then again, too soon.
                vehicleIn.write("show\n")
                vehicleIn.flush()
                val sequence = vehicleOut.waitForLine(20) { it.contains("\"shows\"") }
                    .substringAfter("\"${sender.grantId}\": ").takeWhile { it.isDigit() }.toLong()
                assertTrue(shown.await(20, TimeUnit.SECONDS), "the show listener was called")
                val heard = prompt.get()
                assertEquals("Raise your phone and move it to the beat", heard.text)
                assertEquals(Gesture.RAISE, heard.gesture)
                assertEquals(listOf(0L, 900_000_000L, 2_300_000_000L), heard.beatUtcNs.map { it - heard.startUtcNs })
                assertEquals(sequence, heard.sequence)
                assertEquals(32, heard.nonceHex.length)
                assertTrue(heard.deadlineUtcNs > heard.beatUtcNs.last())
                vehicleIn.write("show\n")
                vehicleIn.flush()
                vehicleOut.waitForLine(20) { it.contains("\"shows\"") }
                val deadline = System.nanoTime() + TimeUnit.SECONDS.toNanos(10)
                while (sender.stats().showRequestsRefused < 1 && System.nanoTime() < deadline) Thread.sleep(50)
                assertEquals(mapOf(ShowRejection.TOO_FREQUENT to 1L), sender.showRejections())
                assertEquals(1L, sender.stats().promptsShown)
            }
        } finally {
            runCatching {
                vehicleIn.write("quit\n")
                vehicleIn.flush()
            }
            if (!vehicle.waitFor(20, TimeUnit.SECONDS)) vehicle.destroyForcibly()
        }
    }
}
