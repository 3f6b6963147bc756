/* The Rendezvous phone core's C ABI (phone_core, cargo feature "ffi"): a rider's phone streaming sealed IMU
 * batches to one vehicle over Zenoh, and hearing back its verified match results and show requests (the
 * vehicle asking a standing rider to move the phone to a beat). See docs/phone_core.md.
 *
 * Strings are NUL-terminated UTF-8. Vectors are interleaved x0, y0, z0, x1, ... Functions that can fail
 * return a negative number (or NULL) and write a one-line reason into `error` (error_len bytes) when given.
 * Use a sender from one app thread; the match and show callbacks run on a Zenoh thread and must return quickly.
 * Hand-written to match src/ffi.rs; a test loads the library through it (phone_core/kotlin). */
#ifndef RENDEZVOUS_PHONE_CORE_H
#define RENDEZVOUS_PHONE_CORE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct RdzvSender RdzvSender;

/* A verified, fresh match result of the granted vehicle. */
typedef struct RdzvMatch {
    int32_t decision;            /* rendezvous.v1.Decision: 1 match, 2 uncertain, 3 insufficient motion, 4 not visible */
    int64_t track_id;            /* the vehicle's track of the nearest candidate */
    float confidence;            /* probability in [0, 1] that track_id is the rider */
    int64_t window_start_utc_ns; /* the matched window, UTC ns */
    int64_t window_end_utc_ns;
    uint64_t sequence;           /* strictly increasing per grant */
} RdzvMatch;

/* The most beats a show request carries (shared_proto.contract.MAX_SHOW_BEATS). */
#define RDZV_MAX_SHOW_BEATS 8

/* A verified, fresh show request of the granted vehicle: tell the rider `text` and pulse haptics and the
 * screen at each of the first beat_count beat_utc_ns. Pointers and arrays are valid during the callback only. */
typedef struct RdzvShowPrompt {
    int32_t gesture;                          /* rendezvous.v1.GestureKind: 1 raise, 2 shake */
    const char *text;                         /* what to tell the rider, e.g. "Raise your phone and move it to the beat" */
    uint32_t beat_count;                      /* 1 to RDZV_MAX_SHOW_BEATS */
    int64_t beat_utc_ns[RDZV_MAX_SHOW_BEATS]; /* the beats, UTC ns (the rest 0) */
    int64_t start_utc_ns;                     /* the first beat, UTC ns */
    int64_t deadline_utc_ns;                  /* after this the vehicle no longer counts an answer, UTC ns */
    uint8_t nonce[16];                        /* the request's fresh bytes (prompted once per nonce) */
    uint64_t sequence;                        /* strictly increasing per grant */
    int64_t shown_utc_ns;                     /* when the core handed the prompt to the app, UTC ns */
} RdzvShowPrompt;

typedef struct RdzvStats {
    uint64_t batches_sent;
    uint64_t payload_bytes_sent;
    uint64_t clock_replies;
    uint64_t matches_delivered;
    uint64_t matches_refused;    /* forged, stale, for another grant, ... */
    uint64_t prompts_shown;
    uint64_t show_requests_refused; /* forged, replayed, stale, too frequent, ...: by reason, rdzv_sender_rejection_count */
} RdzvStats;

typedef void (*RdzvMatchCallback)(void *context, const RdzvMatch *match);
typedef void (*RdzvShowCallback)(void *context, const RdzvShowPrompt *prompt);

/* A fresh per-ride Ed25519 key: 32 private bytes (keep them secret) and the 32-byte public key the booking
 * signs a ride ticket for. 0, or -1. */
int32_t rdzv_ride_key_generate(uint8_t out_private[32], uint8_t out_public[32]);

/* Sign a grant for the vehicle (rdzv-vehicle-v1:...) with the ride key and its booking ticket
 * (rdzv-ticket-v1:...), valid from now for validity_minutes (at most 30, never past the ticket), and start:
 * mode "peer" or "client" (NULL: peer), one endpoint to connect to and/or listen on (NULL: none; a peer
 * without one listens on tcp/127.0.0.1:0). No multicast scouting. on_match and on_show (either may be NULL) are
 * called with context on a Zenoh thread; context must stay valid until rdzv_sender_close. NULL on failure. */
RdzvSender *rdzv_sender_start(const char *ride_id, const char *vehicle_key, const uint8_t ride_key[32],
                              const char *ticket, const char *mode, const char *connect, const char *listen,
                              double validity_minutes, RdzvMatchCallback on_match, RdzvShowCallback on_show,
                              void *context, char *error, size_t error_len);

/* Core Motion samples: seconds_since_boot[count] (CMLogItem.timestamp), user_acceleration_g[count * 3]
 * (userAcceleration, g, Core Motion's sign), rotation_rate_radps[count * 3], received_utc_ns[count] (the
 * wall clock when the app got each sample) or NULL for now. Returns the batches sent, or -1. */
int32_t rdzv_sender_push_core_motion(RdzvSender *sender, size_t count, const double *seconds_since_boot,
                                     const double *user_acceleration_g, const double *rotation_rate_radps,
                                     const int64_t *received_utc_ns, char *error, size_t error_len);

/* Android samples: elapsed_realtime_ns[count] (SensorEvent.timestamp), linear_acceleration_mps2[count * 3]
 * (TYPE_LINEAR_ACCELERATION), gyroscope_radps[count * 3], received_utc_ns[count] or NULL. Batches sent, or -1. */
int32_t rdzv_sender_push_android(RdzvSender *sender, size_t count, const int64_t *elapsed_realtime_ns,
                                 const double *linear_acceleration_mps2, const double *gyroscope_radps,
                                 const int64_t *received_utc_ns, char *error, size_t error_len);

/* 1 once a vehicle subscribes to the stream within timeout_s, 0 if none did, -1 on error. */
int32_t rdzv_sender_wait_for_subscriber(RdzvSender *sender, double timeout_s);

/* The grant id: 32 lowercase hex characters and a NUL into out (out_len >= 33). 0, or -1. */
int32_t rdzv_sender_grant_id(RdzvSender *sender, char *out, size_t out_len);

int32_t rdzv_sender_stats(RdzvSender *sender, RdzvStats *out);

/* How many times the core refused something for reason ("show_forged", "show_too_frequent", "match_stale",
 * "clock_probe_unsealed", "non_finite", ...: phone_sdk's counter names); 0 if never, -1 on error. */
int64_t rdzv_sender_rejection_count(RdzvSender *sender, const char *reason);

/* Withdraw the grant: the vehicle deletes what it holds; nothing more is sent. 0, or -1. */
int32_t rdzv_sender_revoke(RdzvSender *sender, char *error, size_t error_len);

/* Send the pending partial batch, close the session and free the sender (NULL: no-op). 0, or -1. */
int32_t rdzv_sender_close(RdzvSender *sender, char *error, size_t error_len);

#ifdef __cplusplus
}
#endif

#endif
