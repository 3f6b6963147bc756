/* The phone core's C ABI as a C caller sees it through include/rendezvous_phone_core.h (tests/phone_core/test_c_header.py):
 * prints one JSON line with the header's struct layouts (sizes, and each field's offset and size, bytes) and what a few calls
 * return: a ride key made, a sender refused for a bad vehicle key with the core's reason, NULL handles refused. */
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "rendezvous_phone_core.h"

#define FIELD(type, field, last) \
    printf("\"%s\": [%zu, %zu]%s", #field, offsetof(type, field), sizeof(((type *)0)->field), (last) ? "" : ", ")

int main(void) {
    printf("{\"layouts\": {\"RdzvMatch\": {\"size\": %zu, \"fields\": {", sizeof(RdzvMatch));
    FIELD(RdzvMatch, decision, 0);
    FIELD(RdzvMatch, track_id, 0);
    FIELD(RdzvMatch, confidence, 0);
    FIELD(RdzvMatch, window_start_utc_ns, 0);
    FIELD(RdzvMatch, window_end_utc_ns, 0);
    FIELD(RdzvMatch, sequence, 1);
    printf("}}, \"RdzvShowPrompt\": {\"size\": %zu, \"fields\": {", sizeof(RdzvShowPrompt));
    FIELD(RdzvShowPrompt, gesture, 0);
    FIELD(RdzvShowPrompt, text, 0);
    FIELD(RdzvShowPrompt, beat_count, 0);
    FIELD(RdzvShowPrompt, beat_utc_ns, 0);
    FIELD(RdzvShowPrompt, start_utc_ns, 0);
    FIELD(RdzvShowPrompt, deadline_utc_ns, 0);
    FIELD(RdzvShowPrompt, nonce, 0);
    FIELD(RdzvShowPrompt, sequence, 0);
    FIELD(RdzvShowPrompt, shown_utc_ns, 1);
    printf("}}, \"RdzvStats\": {\"size\": %zu, \"fields\": {", sizeof(RdzvStats));
    FIELD(RdzvStats, batches_sent, 0);
    FIELD(RdzvStats, payload_bytes_sent, 0);
    FIELD(RdzvStats, clock_replies, 0);
    FIELD(RdzvStats, matches_delivered, 0);
    FIELD(RdzvStats, matches_refused, 0);
    FIELD(RdzvStats, prompts_shown, 0);
    FIELD(RdzvStats, show_requests_refused, 1);
    printf("}}}, ");

    uint8_t private_key[32], public_key[32];
    printf("\"ride_key\": %d, ", rdzv_ride_key_generate(private_key, public_key));
    char error[256] = "";
    RdzvSender *sender = rdzv_sender_start("ride-c-1", "rdzv-vehicle-v1:nonsense", private_key, "rdzv-ticket-v1:AA", "peer",
                                           NULL, NULL, 10.0, NULL, NULL, NULL, error, sizeof error);
    RdzvStats stats;
    memset(&stats, 0, sizeof stats);
    printf("\"started\": %s, \"start_error\": \"%s\", \"null_stats\": %d, \"null_rejection_count\": %lld, \"null_close\": %d}\n",
           sender == NULL ? "false" : "true", error, rdzv_sender_stats(NULL, &stats),
           (long long)rdzv_sender_rejection_count(NULL, "show_stale"), rdzv_sender_close(NULL, NULL, 0));
    return 0;
}
